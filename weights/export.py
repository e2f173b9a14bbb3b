#!/usr/bin/env python3
"""Writes a stride weights file (safetensors, DESIGN.md "Weights file").

  python3 weights/export.py --arch NAME (--random --seed S | --checkpoint F) --out W.safetensors

--random: random weights with BatchNorm statistics calibrated on random maps
(so every layer sees unit-scale activations: what parity tests need).
--checkpoint: a torch.save()d GraphNet state_dict, or a dict with
"state_dict" and optionally "normalization" and "provenance".
The file stores a reference input and its output, recomputed by the C++ engine at load.
"""

import argparse
import json
import os
import sys

import numpy as np
import torch

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from stride_weights import archs, safetensors_io  # noqa: E402
from stride_weights.graph_net import GraphNet, geometry  # noqa: E402
from stride_weights.model_io import CHECK_PREFIX, query  # noqa: E402

RESOLUTION = 0.04  # m per cell, ArtPlanner's map


def random_map(rng, rows, cols, scale=0.5):
    """Smooth random terrain plus steps and noise, metres."""
    x = np.arange(rows)[:, None] / rows
    y = np.arange(cols)[None, :] / cols
    h = np.zeros((rows, cols))
    for _ in range(6):
        fx, fy, ph = rng.uniform(0.5, 6), rng.uniform(0.5, 6), rng.uniform(0, 2 * np.pi)
        h += rng.normal(0, scale / 3) * np.sin(2 * np.pi * (fx * x + fy * y) + ph)
    h += 0.2 * scale * (rng.random((rows, cols)) > 0.7) + rng.normal(0, 0.02, (rows, cols))
    return h.astype(np.float32)


def random_edges(rng, count, rows, cols, resolution, origin=(0.0, 0.0)):
    sx = origin[0] + rng.uniform(0, (rows - 1) * resolution, count)
    sy = origin[1] + rng.uniform(0, (cols - 1) * resolution, count)
    d = rng.uniform(0.0, 0.5, count)
    a = rng.uniform(-np.pi, np.pi, count)
    e = np.stack([sx, sy, rng.uniform(-np.pi, np.pi, count), sx + d * np.cos(a), sy + d * np.sin(a),
                  rng.uniform(-np.pi, np.pi, count)], axis=1)
    return e.astype(np.float32)


def run_random_map(net, rng, size, count):
    """The network on one random size x size map at a random height (as the
    maps it will see) and `count` random edges from random feature cells."""
    heights = random_map(rng, size, size) + np.float32(rng.uniform(-0.2, 0.2))
    feats = net.map_pass(torch.from_numpy(heights)[None, None])[0]
    c, fh, fw = feats.shape
    idx = rng.integers(0, fh * fw, count)
    feature = feats.reshape(c, -1)[:, torch.from_numpy(idx)].T.contiguous()
    net.head(feature, torch.from_numpy(random_edges(rng, count, size, size, RESOLUTION)))


def randomize(net, arch, seed):
    """Random weights; BatchNorm statistics from random maps, then a random affine."""
    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    net.layers.apply(lambda m: m.reset_parameters() if hasattr(m, "reset_parameters") else None)
    for m in net.layers.values():
        if isinstance(m, torch.nn.modules.batchnorm._BatchNorm):
            m.momentum = None  # cumulative average
    rf, stride, _ = geometry(arch)
    net.train()
    size = rf + 24 * stride
    with torch.no_grad():
        for _ in range(8):
            run_random_map(net, rng, size, 1024)
        for m in net.layers.values():
            if isinstance(m, torch.nn.modules.batchnorm._BatchNorm):
                m.weight.uniform_(0.6, 1.4)
                m.bias.normal_(0.0, 0.2)
                m.momentum = 0.1
    net.eval()
    # Shift each output layer so 90% of its pre-activations are positive over
    # several random maps at random heights: ReLU outputs are then mostly
    # active and sigmoids spread on any such map (a parity test on outputs
    # that are all zero would test nothing). One map is not enough: a random
    # network's outputs swing with the map.
    finals = [m for m in net.layers.values() if isinstance(m, torch.nn.Linear) and m.out_features == 1]
    seen = {id(m): [] for m in finals}
    hooks = [m.register_forward_hook(lambda mod, inp, out: seen[id(mod)].append(out)) for m in finals]
    with torch.no_grad():
        for _ in range(8):
            run_random_map(net, rng, size, 512)
        for m in finals:
            out = torch.cat(seen[id(m)])
            m.bias.add_(-torch.quantile(out, 0.1))
    for h in hooks:
        h.remove()


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--arch", required=True, choices=sorted(archs.ARCHS))
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument("--random", action="store_true", help="random weights")
    src.add_argument("--checkpoint", help="torch.save()d state_dict or dict with 'state_dict'")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--time-max", type=float, default=None, help="s (dataset maximum)")
    p.add_argument("--energy-max", type=float, default=None, help="J (dataset maximum)")
    p.add_argument("--out", required=True)
    args = p.parse_args(argv)

    arch = archs.get_arch(args.arch)
    net = GraphNet(arch)
    normalization = {"time_max": 20.0, "energy_max": 2000.0}
    provenance = {"source": "random", "seed": args.seed}
    if args.random:
        randomize(net, arch, args.seed)
    else:
        ckpt = torch.load(args.checkpoint, map_location="cpu")
        state = ckpt.get("state_dict", ckpt) if isinstance(ckpt, dict) else ckpt
        net.load_state_dict(state)
        net.eval()
        if isinstance(ckpt, dict) and "normalization" in ckpt:
            normalization = {k: float(ckpt["normalization"][k]) for k in ("time_max", "energy_max")}
        provenance = dict(ckpt.get("provenance", {})) if isinstance(ckpt, dict) else {}
        provenance["source"] = os.path.basename(args.checkpoint)
    if args.time_max is not None:
        normalization["time_max"] = args.time_max
    if args.energy_max is not None:
        normalization["energy_max"] = args.energy_max

    rf, stride, offset = geometry(arch)
    tensors = {k: v.numpy() for k, v in net.tensors().items()}
    rng = np.random.default_rng(args.seed + 1)
    size = rf + 3 * stride + 1
    check_map = random_map(rng, size, size)
    check_edges = random_edges(rng, 16, size, size, RESOLUTION)
    reference = archs.REFERENCE[archs.HEIGHTS[args.arch]]
    check_out, _ = query(net, arch, check_map, RESOLUTION, (0.0, 0.0), check_edges)
    tensors[CHECK_PREFIX + "map"] = check_map
    tensors[CHECK_PREFIX + "edges"] = check_edges
    tensors[CHECK_PREFIX + "output"] = check_out
    metadata = {
        "stride.arch": json.dumps(arch),
        "stride.input": json.dumps({"resolution": RESOLUTION, "patch_size": rf, "feature_stride": stride,
                                    "feature_offset": offset, "heights": archs.HEIGHTS[args.arch],
                                    "reference": reference}),
        "stride.normalization": json.dumps(normalization),
        "stride.provenance": json.dumps(provenance),
    }
    safetensors_io.write(args.out, tensors, metadata)
    print(f"wrote {args.out}: {args.arch}, {sum(v.size for k, v in tensors.items() if not k.startswith(CHECK_PREFIX))} parameters")


if __name__ == "__main__":
    main()
