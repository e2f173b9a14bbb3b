#!/usr/bin/env bash
# Sets up a fresh Debian 12 machine, builds stride and runs its main job on
# the shipped defaults: a small labelled dataset (configs/datagen.yaml, a few
# minutes on 2 cores), its summary and pictures.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install-deps.sh
bash scripts/build.sh
mkdir -p out
./build/apps/stride terrain --config configs/terrain.yaml --gallery out/terrain_gallery.png
./build/apps/stride datagen --config configs/datagen.yaml --out out/dataset
./build/apps/stride dataset info out/dataset --png out/dataset_stats.png
echo "demo: dataset in out/dataset (resumes if run again), pictures in out/dataset_stats.png and out/terrain_gallery.png"
