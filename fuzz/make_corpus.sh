#!/usr/bin/env bash
# Regenerates the committed seed corpora, fuzz/corpus/<target>/: the
# safetensors seeds from the target's own builder (tiny_model.h: every layer
# op, a 9 x 9 FFT convolution), the others from make_corpus.py (numpy). The
# point-cloud seeds (corpus/pcd: small hand-written .pcd and .npy files) are
# kept as they are.
#
#   bash fuzz/make_corpus.sh [BUILD_DIR]     (default: build, after scripts/build.sh)
set -euo pipefail
cd "$(dirname "$0")/.."
build=${1:-build}
for d in fuzz/corpus/*/; do [[ $d == fuzz/corpus/pcd/ ]] || rm -rf "$d"; done
"$build"/fuzz/fuzz_safetensors_replay --write-seeds fuzz/corpus/safetensors
/usr/bin/python3 fuzz/make_corpus.py fuzz/corpus
