#!/usr/bin/env bash
# Sets up a fresh Debian 12 machine, builds stride and runs every test:
#
#   1. plain     the Release build (build/): every C++ GoogleTest suite, the
#                fuzz corpora replayed, and the Python tests, through CTest
#   2. asan      every C++ test again, built with Clang under AddressSanitizer
#                + UBSan, libraries included (scripts/sanitize.sh asan-ubsan)
#   3. tsan      the threaded tests under ThreadSanitizer (scripts/sanitize.sh tsan)
#   4. fuzz      each file reader's libFuzzer target for FUZZ_SECONDS (default
#                140) from its committed corpus (scripts/fuzz.sh all)
#
# Any failure stops the run with a non-zero exit. STRIDE_TEST_STAGES (e.g.
# "plain" or "asan fuzz") runs only some stages; each stage's time is printed.
set -euo pipefail
cd "$(dirname "$0")/.."
stages=${STRIDE_TEST_STAGES:-plain asan tsan fuzz}
fuzz_seconds=${FUZZ_SECONDS:-140}
bash scripts/install-deps.sh
timings=()
run_stage() {
  local name=$1
  shift
  [[ " $stages " == *" $name "* ]] || return 0
  echo "test: stage $name: $*"
  local start=$SECONDS
  "$@"
  timings+=("$name $((SECONDS - start)) s")
  echo "test: stage $name passed in $((SECONDS - start)) s"
}
plain() {
  bash scripts/build.sh
  ctest --test-dir build --output-on-failure -j"$(nproc)"
}
run_stage plain plain
run_stage asan bash scripts/sanitize.sh asan-ubsan
run_stage tsan bash scripts/sanitize.sh tsan
run_stage fuzz bash scripts/fuzz.sh all "$fuzz_seconds"
echo "test: all stages passed:"
printf '  %s\n' "${timings[@]}"
