#!/usr/bin/env bash
# Runs the C++ tests under a sanitizer (builds what it needs first):
#
#   bash scripts/sanitize.sh asan-ubsan   every C++ test (CTest) in build-asan/
#       under AddressSanitizer + UBSan, the fuzz corpora replayed included.
#       Not run: the Python tests (python.*: the interpreter is not
#       instrumented, and they test the Python side) and slurm.integration
#       (it installs and starts a Slurm cluster; it only runs the program).
#       The install tests do not exist in a sanitizer build (static libraries).
#   bash scripts/sanitize.sh tsan         the threaded tests in build-tsan/
#       under ThreadSanitizer: datagen with 2 threads (DatasetJob.*), the
#       engine's thread pool and its 2-thread parity test, and two planners
#       sharing one cost network from two threads (PlannerThreads.*).
#
# Any report fails the run (halt_on_error). TSan's only suppressions are
# for OpenCV and TBB internals (scripts/tsan.supp). The slowest
# tests run reduced (STRIDE_TEST_REDUCED=1; README, "Tests").
set -euo pipefail
cd "$(dirname "$0")/.."
mode=${1:-}
export STRIDE_TEST_REDUCED=1
jobs=$(nproc)
case "$mode" in
  asan-ubsan)
    bash scripts/build.sh asan-ubsan
    export ASAN_OPTIONS=halt_on_error=1:abort_on_error=1:detect_leaks=1:strict_string_checks=1
    export UBSAN_OPTIONS=halt_on_error=1:print_stacktrace=1
    ctest --test-dir build-asan --output-on-failure -j"$jobs" -E '^(python\.|slurm\.)'
    ;;
  tsan)
    bash scripts/build.sh tsan stride dataset_test inference_test planner_test
    # OpenCV's loops run on TBB workers that TSan cannot see into: their
    # reports are suppressed, and why is in scripts/tsan.supp.
    export TSAN_OPTIONS="halt_on_error=1:second_deadlock_stack=1:suppressions=$PWD/scripts/tsan.supp"
    ctest --test-dir build-tsan --output-on-failure -j"$jobs" \
      -R '^(DatasetJob\.|ThreadPoolTest\.|CostModelParityTest\.MatchesPyTorchOn200x200MapWithTwoThreads$|PlannerThreads\.)'
    ;;
  *)
    echo "usage: scripts/sanitize.sh asan-ubsan|tsan" >&2
    exit 2
    ;;
esac
