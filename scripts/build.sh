#!/usr/bin/env bash
# Configures and builds stride.
#
#   bash scripts/build.sh                        Release, portable, warnings as
#       errors, in build/. As root it then installs it into /usr/local
#       (libraries, headers, CMake package, the program, the Python module and
#       the shipped data in share/stride), so that `import stride` and
#       find_package(stride) work; elsewhere it says how.
#   bash scripts/build.sh asan-ubsan [TARGET...]  Clang, AddressSanitizer +
#       UBSan over every target (libraries included) and the libFuzzer targets
#       of fuzz/, in build-asan/ (cmake/StrideSanitizers.cmake). Never installed.
#   bash scripts/build.sh tsan [TARGET...]        Clang, ThreadSanitizer, in
#       build-tsan/. Never installed.
#
# TARGETs limit a sanitizer build to those targets (and what they need).
set -euo pipefail
cd "$(dirname "$0")/.."
mode=${1:-release}
case "$mode" in
  release)
    cmake -S . -B build -DCMAKE_BUILD_TYPE=Release -DSTRIDE_WERROR=ON >/dev/null
    cmake --build build -j"$(nproc)"
    if [[ $(id -u) -eq 0 ]]; then
      cmake --install build --prefix /usr/local >/dev/null
      ldconfig
      echo "build: installed into /usr/local (python3 -c 'import stride'; find_package(stride))"
    else
      echo "build: not installed (not root): sudo cmake --install build --prefix /usr/local && sudo ldconfig"
    fi
    ;;
  asan-ubsan | tsan)
    shift
    dir=build-asan fuzz=ON
    [[ $mode == tsan ]] && dir=build-tsan fuzz=OFF
    for tool in clang++-14; do
      command -v $tool >/dev/null || { echo "build: $mode needs $tool (bash scripts/install-deps.sh)" >&2; exit 1; }
    done
    cmake -S . -B $dir -DCMAKE_BUILD_TYPE=Release -DCMAKE_CXX_COMPILER=clang++-14 \
      -DSTRIDE_SANITIZE=$mode -DSTRIDE_FUZZ=$fuzz >/dev/null
    targets=()
    for t in "$@"; do targets+=(--target "$t"); done
    cmake --build $dir -j"$(nproc)" "${targets[@]}"
    echo "build: $mode build in $dir/"
    ;;
  *)
    echo "usage: scripts/build.sh [asan-ubsan|tsan [TARGET...]]" >&2
    exit 2
    ;;
esac
