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
# Any report fails the run (halt_on_error); no suppressions. The slowest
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
    export TSAN_OPTIONS=halt_on_error=1:second_deadlock_stack=1
    # OpenCV's parallel loops run on TBB workers inside uninstrumented
    # libraries, whose synchronisation TSan cannot see: it reported a "race"
    # between a worker's allocation and the caller's free inside
    # libopencv_imgproc (map processing). This stage checks stride's own
    # threads, so OpenCV runs its loops on the calling thread here.
    export OPENCV_FOR_THREADS_NUM=1
    ctest --test-dir build-tsan --output-on-failure -j"$jobs" \
      -R '^(DatasetJob\.|ThreadPoolTest\.|CostModelParityTest\.MatchesPyTorchOn200x200MapWithTwoThreads$|PlannerThreads\.)'
    ;;
  *)
    echo "usage: scripts/sanitize.sh asan-ubsan|tsan" >&2
    exit 2
    ;;
esac
