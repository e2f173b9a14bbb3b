#!/usr/bin/env bash
# Coverage-guided fuzzing with libFuzzer (Clang) of one file reader, or of
# all of them one after the other:
#
#   bash scripts/fuzz.sh TARGET|all SECONDS
#
# TARGET: safetensors, npz, dataset or yaml (fuzz/README.md). Builds the
# asan-ubsan tree (build-asan/) if needed, then runs build-asan/fuzz/fuzz_TARGET
# for SECONDS, starting from the committed seeds (fuzz/corpus/TARGET) and the
# regression inputs (tests/regressions/TARGET), and growing a working corpus
# in fuzz-out/TARGET/corpus (not committed). Prints, per target: executions,
# edges covered (libFuzzer's "cov") when the seeds are loaded and at the end,
# corpus size and crashes. A crash, sanitizer report, timeout or
# out-of-memory input is saved as fuzz-out/TARGET/crash-... (or timeout-,
# oom-, leak-) and makes the script exit 1; add it to tests/regressions/TARGET
# once fixed.
set -euo pipefail
cd "$(dirname "$0")/.."
all_targets=(safetensors npz dataset yaml pcd)
if [[ $# -ne 2 || ! $2 =~ ^[0-9]+$ ]]; then
  echo "usage: scripts/fuzz.sh ${all_targets[*]// /|}|all SECONDS" >&2
  exit 2
fi
if [[ $1 == all ]]; then targets=("${all_targets[@]}"); else targets=("$1"); fi
seconds=$2
for t in "${targets[@]}"; do
  [[ " ${all_targets[*]} " == *" $t "* ]] || { echo "fuzz: unknown target '$t' (${all_targets[*]})" >&2; exit 2; }
done
fuzzers=()
for t in "${targets[@]}"; do fuzzers+=("fuzz_$t"); done
bash scripts/build.sh asan-ubsan "${fuzzers[@]}" >/dev/null

export ASAN_OPTIONS=halt_on_error=1:abort_on_error=1:detect_leaks=1
export UBSAN_OPTIONS=halt_on_error=1:print_stacktrace=1
failed=0
printf '%-12s %10s %8s %8s %10s %8s %7s\n' target executions "cov@0" "cov@end" corpus crashes seconds
for t in "${targets[@]}"; do
  out=fuzz-out/$t
  mkdir -p "$out/corpus"
  seeds=(fuzz/corpus/$t)
  [[ -d tests/regressions/$t ]] && seeds+=(tests/regressions/$t)
  log=$out/fuzz.log
  start=$(date +%s)
  rc=0
  # -timeout: one input may take at most 25 s (the self-check's cap keeps a
  # load far below); -rss_limit_mb / -malloc_limit_mb: 2 GB.
  build-asan/fuzz/fuzz_$t "$out/corpus" "${seeds[@]}" -max_total_time="$seconds" \
    -timeout=25 -rss_limit_mb=2048 -malloc_limit_mb=2048 -print_final_stats=1 \
    -artifact_prefix="$out/" >"$log" 2>&1 || rc=$?
  took=$(($(date +%s) - start))
  cov0=$(grep -m1 -oP 'INITED cov: \K[0-9]+' "$log" || echo "?")
  cov1=$(grep -oP '#[0-9]+\s+\S+\s+cov: \K[0-9]+' "$log" | tail -1 || true)
  execs=$(grep -oP 'stat::number_of_executed_units: \K[0-9]+' "$log" || grep -oP '^#\K[0-9]+' "$log" | tail -1 || echo "?")
  corpus=$(find "$out/corpus" -type f | wc -l)
  crashes=$(find "$out" -maxdepth 1 -type f \( -name 'crash-*' -o -name 'leak-*' -o -name 'timeout-*' -o -name 'oom-*' \) | wc -l)
  printf '%-12s %10s %8s %8s %10s %8s %7s\n' "$t" "$execs" "$cov0" "${cov1:-?}" "$corpus" "$crashes" "$took"
  if [[ $rc -ne 0 || $crashes -ne 0 ]]; then
    failed=1
    echo "fuzz: $t failed (exit $rc); its log: $log" >&2
    grep -m1 -B2 -A25 -E 'ERROR: (AddressSanitizer|LeakSanitizer|libFuzzer)|runtime error:|unexpected exception' "$log" >&2 || tail -30 "$log" >&2
  fi
done
exit $failed
