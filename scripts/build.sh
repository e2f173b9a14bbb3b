#!/usr/bin/env bash
# Configures and builds stride (Release, portable, warnings as errors) in build/.
# As root it then installs it into /usr/local (libraries, headers, CMake
# package, the program, the Python module and the shipped data in
# share/stride), so that `import stride` and find_package(stride) work;
# elsewhere it says how.
set -euo pipefail
cd "$(dirname "$0")/.."
cmake -S . -B build -DCMAKE_BUILD_TYPE=Release -DSTRIDE_WERROR=ON >/dev/null
cmake --build build -j"$(nproc)"
if [[ $(id -u) -eq 0 ]]; then
  cmake --install build --prefix /usr/local >/dev/null
  ldconfig
  echo "build: installed into /usr/local (python3 -c 'import stride'; find_package(stride))"
else
  echo "build: not installed (not root): sudo cmake --install build --prefix /usr/local && sudo ldconfig"
fi
