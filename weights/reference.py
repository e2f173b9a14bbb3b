#!/usr/bin/env python3
"""The cost query of `stride infer`, computed in PyTorch (the parity reference).

  python3 weights/reference.py --weights W --map map.npz --edges edges.npy --out ref.npy
  python3 weights/reference.py --weights W --data DATASET_DIR --out ref.npy

Writes float32 [B, 3]: time (s), energy (J), risk. --normalized writes the
network's normalised time and energy instead; --features F.npy also writes the
map pass output [C, h, w]. With --data: one row per dataset sample, each
sample's edge on its own patch, in the order `stride evaluate --predictions`
writes.
"""

import argparse
import os
import sys

import numpy as np
import torch

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from stride_weights.model_io import LoadedModel, query  # noqa: E402


def dataset_query(model, directory, batch=256):
    """Time (s), energy (J), risk for every sample of a dataset: the edge from
    the start (patch origin at 0, the start's own feature) to the goal."""
    import stride_dataset
    data = stride_dataset.load_dataset(directory)
    out = []
    with torch.no_grad():
        for k in range(0, len(data["index"]), batch):
            # Patches are relative to the start already, as in training: no reference.
            patch = torch.from_numpy(np.ascontiguousarray(data["patch"][k:k + batch][:, None]))
            s, g = data["start"][k:k + batch], data["goal"][k:k + batch]
            edges = np.zeros((len(s), 6), np.float32)
            edges[:, 2] = s[:, 2]
            edges[:, 3:5] = g[:, :2] - s[:, :2]
            edges[:, 5] = g[:, 2]
            feats = model.net.map_pass(patch)[:, :, 0, 0]
            out.append(model.net.head(feats, torch.from_numpy(edges)).numpy().astype(np.float64))
    out = np.concatenate(out)
    out[:, 0] *= model.normalization["time_max"]
    out[:, 1] *= model.normalization["energy_max"]
    return out


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--weights", required=True)
    p.add_argument("--map")
    p.add_argument("--edges")
    p.add_argument("--data", help="a dataset directory instead of --map and --edges")
    p.add_argument("--out", required=True)
    p.add_argument("--normalized", action="store_true")
    p.add_argument("--features", help="also write the map pass output here (.npy)")
    p.add_argument("--threads", type=int, default=1)
    args = p.parse_args(argv)
    torch.set_num_threads(args.threads)

    model = LoadedModel(args.weights)
    if args.data:
        out = dataset_query(model, args.data)
        if args.normalized:
            out[:, 0] /= model.normalization["time_max"]
            out[:, 1] /= model.normalization["energy_max"]
        np.save(args.out, out.astype(np.float32))
        return
    if not args.map or not args.edges:
        p.error("--map and --edges are required without --data")
    m = np.load(args.map)
    heights = np.asarray(m["elevation"], dtype=np.float32)
    resolution = float(m["resolution"])
    origin = np.asarray(m["origin"], dtype=np.float64).reshape(2)
    edges = np.load(args.edges).astype(np.float32).reshape(-1, 6)
    out, feats = query(model.net, model.arch, heights, resolution, origin, edges, model.input)
    if not args.normalized:
        out[:, 0] *= model.normalization["time_max"]
        out[:, 1] *= model.normalization["energy_max"]
    np.save(args.out, out.astype(np.float32))
    if args.features:
        np.save(args.features, feats.astype(np.float32))


if __name__ == "__main__":
    main()
