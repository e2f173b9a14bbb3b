#!/usr/bin/env python3
"""Writes one parity case for the C++ tests (a safetensors file, read back by
the C++ reader): a random map with its origin, random edges, PyTorch's
normalised outputs and map-pass features, and a few start patches with the
CNN's feature on each patch alone.

  make_case.py --weights W --rows R --cols C --edges B --seed S --out case.safetensors
"""

import argparse
import json
import os
import sys

import numpy as np
import torch

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "..", "weights"))
from export import random_edges, random_map  # noqa: E402
from stride_weights import safetensors_io  # noqa: E402
from stride_weights.graph_net import feature_index, geometry  # noqa: E402
from stride_weights.model_io import LoadedModel, query  # noqa: E402


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--weights", required=True)
    p.add_argument("--rows", type=int, required=True)
    p.add_argument("--cols", type=int, required=True)
    p.add_argument("--edges", type=int, default=64)
    p.add_argument("--patches", type=int, default=4)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", required=True)
    a = p.parse_args()
    torch.set_num_threads(1)
    model = LoadedModel(a.weights)
    res = float(model.input["resolution"])
    rng = np.random.default_rng(a.seed)
    origin = (float(rng.uniform(-5, 5)), float(rng.uniform(-5, 5)))
    # Raw-height networks see maps near the heights they were calibrated on;
    # relative (zero-sum) ones any offset.
    shift = 2.0 if model.input["heights"] == "relative" else 0.2
    heights = random_map(rng, a.rows, a.cols) + np.float32(rng.uniform(-shift, shift))
    edges = random_edges(rng, a.edges, a.rows, a.cols, res, origin)
    out, feats = query(model.net, model.arch, heights, res, origin, edges)
    rf, stride, offset = geometry(model.arch)
    starts = edges[: a.patches, :2].astype(np.float64)
    u = feature_index(starts[:, 0], origin[0], res, rf, stride, offset, feats.shape[1])
    v = feature_index(starts[:, 1], origin[1], res, rf, stride, offset, feats.shape[2])
    # Windows of padded networks may hang over the border: zero padding there.
    pad = max(0, -offset)
    padded = np.pad(heights, pad)
    patches = np.stack([padded[stride * i + offset + pad: stride * i + offset + pad + rf,
                               stride * j + offset + pad: stride * j + offset + pad + rf]
                        for i, j in zip(u, v)])
    with torch.no_grad():
        patch_feats = model.net.map_pass(torch.from_numpy(patches)[:, None])[:, :, 0, 0].numpy()
    tensors = {"map": heights, "edges": edges, "expected": out, "features": feats,
               "patches": patches, "patch_features": patch_feats,
               "patch_index": np.stack([u, v], axis=1).astype(np.float32)}
    safetensors_io.write(a.out, tensors, {"origin": json.dumps(origin), "resolution": json.dumps(res)})


if __name__ == "__main__":
    main()
