#!/usr/bin/env bash
# Sets up a fresh Debian 12 machine, builds stride and runs its main job on
# the shipped defaults, end to end: a small labelled dataset
# (configs/datagen.yaml, a few minutes on 2 cores), its summary and
# pictures, the shipped cost network evaluated on it, and a plan with that
# network across a generated terrain.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install-deps.sh
bash scripts/build.sh
stride=./build/apps/stride
weights=weights/motion_cost.safetensors
mkdir -p out
$stride terrain --config configs/terrain.yaml --gallery out/terrain_gallery.png
$stride datagen --config configs/datagen.yaml --out out/dataset
$stride dataset info out/dataset --png out/dataset_stats.png
echo "demo: the shipped network on the demo dataset (not its training data):"
$stride evaluate --weights $weights --data out/dataset
$stride terrain --config configs/terrain.yaml --type steps --difficulty 0.4 --seed 3 \
  --out out/plan_terrain.npz
$stride plan --weights $weights --map out/plan_terrain.npz --start=-3,-3,0 --goal 3,3,0 \
  --seed 1 --out out/path.json --png out/plan.png
echo "demo: dataset in out/dataset (resumes if run again); pictures:"
echo "  out/terrain_gallery.png  every terrain type at difficulty 0, 0.5 and 1"
echo "  out/dataset_stats.png    the demo dataset's labels and statistics"
echo "  out/plan.png             the plan on out/plan_terrain.npz (path in out/path.json)"
