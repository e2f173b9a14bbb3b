#!/usr/bin/env bash
# Installs every Debian package stride needs to build, test and train.
# Idempotent: packages already present are left alone, and apt is not
# touched at all when nothing is missing. Needs root (or sudo).
set -euo pipefail

packages=(
  # toolchain
  build-essential cmake pkg-config git
  # sanitizer builds and libFuzzer (scripts/sanitize.sh, scripts/fuzz.sh): the
  # compiler-rt runtimes are only a Recommends of clang, so named here
  clang-14 libclang-rt-14-dev llvm-14
  # libraries of the C++ modules
  libeigen3-dev            # core, terrain, inference
  libyaml-cpp-dev          # strict config loading (core)
  nlohmann-json3-dev       # JSON output, manifests, safetensors headers
  libcli11-dev             # command-line parsing (apps)
  libzip-dev zlib1g-dev    # .npz map and dataset files (terrain)
  libopencv-core-dev libopencv-imgproc-dev libopencv-imgcodecs-dev libopencv-photo-dev  # photo: bench inpaint peer
  libbullet-dev            # physics rollouts (datagen)
  liburdfdom-dev           # the robot model from its URDF (datagen)
  libconsole-bridge-dev    # urdfdom's logger (datagen silences it)
  libceres-dev             # path refinement (planner)
  libfcl-dev               # reference collision checks (planner)
  libssl-dev               # sha256 of dataset chunks
  libgtest-dev libgmock-dev
  pybind11-dev python3-dev  # the `stride` Python module
  # Python side: training, export, reference computations, tests
  python3 python3-numpy python3-torch python3-pytest python3-matplotlib
)

missing=()
for p in "${packages[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q 'install ok installed'; then
    missing+=("$p")
  fi
done

if ((${#missing[@]} == 0)); then
  echo "install-deps: all ${#packages[@]} packages present"
  exit 0
fi

SUDO=""
if [[ $(id -u) -ne 0 ]]; then
  command -v sudo >/dev/null || { echo "install-deps: need root or sudo to install: ${missing[*]}" >&2; exit 1; }
  SUDO=sudo
fi
echo "install-deps: installing ${missing[*]}"
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
$SUDO apt-get install -y --no-install-recommends "${missing[@]}"
