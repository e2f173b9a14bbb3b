#!/usr/bin/env python3
"""The cost query of `stride infer`, computed in PyTorch (the parity reference).

  python3 weights/reference.py --weights W --map map.npz --edges edges.npy --out ref.npy

Writes float32 [B, 3]: time (s), energy (J), risk. --normalized writes the
network's normalised time and energy instead; --features F.npy also writes the
map pass output [C, h, w].
"""

import argparse
import os
import sys

import numpy as np
import torch

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from stride_weights.model_io import LoadedModel, query  # noqa: E402


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--weights", required=True)
    p.add_argument("--map", required=True)
    p.add_argument("--edges", required=True)
    p.add_argument("--out", required=True)
    p.add_argument("--normalized", action="store_true")
    p.add_argument("--features", help="also write the map pass output here (.npy)")
    p.add_argument("--threads", type=int, default=1)
    args = p.parse_args(argv)
    torch.set_num_threads(args.threads)

    model = LoadedModel(args.weights)
    m = np.load(args.map)
    heights = np.asarray(m["elevation"], dtype=np.float32)
    resolution = float(m["resolution"])
    origin = np.asarray(m["origin"], dtype=np.float64).reshape(2)
    edges = np.load(args.edges).astype(np.float32).reshape(-1, 6)
    out, feats = query(model.net, model.arch, heights, resolution, origin, edges)
    if not args.normalized:
        out[:, 0] *= model.normalization["time_max"]
        out[:, 1] *= model.normalization["energy_max"]
    np.save(args.out, out.astype(np.float32))
    if args.features:
        np.save(args.features, feats.astype(np.float32))


if __name__ == "__main__":
    main()
