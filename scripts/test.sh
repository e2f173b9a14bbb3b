#!/usr/bin/env bash
# Sets up a fresh Debian 12 machine, builds stride and runs every test
# (C++ GoogleTest suites and the Python tests, through CTest).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install-deps.sh
bash scripts/build.sh
ctest --test-dir build --output-on-failure -j"$(nproc)"
