#!/usr/bin/env bash
# Sets up a fresh Debian 12 machine, builds stride and runs its main job on
# the shipped defaults: for now, the gallery of every terrain type.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install-deps.sh
bash scripts/build.sh
mkdir -p out
./build/apps/stride terrain --config configs/terrain.yaml --gallery out/terrain_gallery.png
./build/apps/stride terrain --config configs/terrain.yaml --type stairs --difficulty 0.5 --seed 1 \
  --out out/stairs.npz --png out/stairs.png
echo "demo: pictures in out/terrain_gallery.png and out/stairs.png"
