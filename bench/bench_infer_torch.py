#!/usr/bin/env python3
"""PyTorch peer of `stride bench infer`: the same query (map pass over a
height array, then the edge head on a batch of edges) through the GraphNet of
a weights file with BatchNorm folded, warm, at a given thread count. Prints
JSON: median seconds of the map pass, the head (gather + motion features +
MLP) and both together, plus the normalised outputs' checksum.

  bench_infer_torch.py --weights W --heights H.npy --edges E.npy --resolution R --threads T --repeats N
"""

import argparse
import copy
import json
import os
import statistics
import sys
import time

import numpy as np
import torch

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "weights"))
from stride_weights.graph_net import MotionFeatures, fold_batchnorm, geometry, motion_features  # noqa: E402
from stride_weights.model_io import LoadedModel  # noqa: E402


class ConvLayoutMotion(torch.nn.Module):
    """Motion features as [1, 10, B, 1] (for 1x1-conv heads)."""

    def forward(self, edges):
        return motion_features(edges, torch.float32).T[None, :, :, None]


def conv_layout(net):
    """A copy of a BN-folded net whose head runs as 1x1 convolutions on
    [1, C, B, 1] (PyTorch's oneDNN path; nn.Linear here uses a slow BLAS)."""
    net = copy.deepcopy(net)
    for name, m in list(net.layers.items()):
        if isinstance(m, torch.nn.Linear):
            conv = torch.nn.Conv2d(m.in_features, m.out_features, 1, bias=m.bias is not None)
            with torch.no_grad():
                conv.weight.copy_(m.weight[:, :, None, None])
                if m.bias is not None:
                    conv.bias.copy_(m.bias)
            net.layers[name] = conv
        elif isinstance(m, MotionFeatures):
            net.layers[name] = ConvLayoutMotion()
    return net.eval()


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--weights", required=True)
    p.add_argument("--heights", required=True)
    p.add_argument("--edges", required=True)
    p.add_argument("--resolution", type=float, required=True)
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--out", help="write the normalised outputs here (.npy)")
    a = p.parse_args()
    torch.set_num_threads(a.threads)
    model = LoadedModel(a.weights)
    net = fold_batchnorm(model.net)
    for m in net.layers.values():
        if isinstance(m, MotionFeatures):
            m.dtype = torch.float32  # the fast path: no float64 round trip
    rf, stride, offset = geometry(model.arch)
    heights = torch.from_numpy(np.load(a.heights).astype(np.float32))[None, None]
    edges_np = np.load(a.edges).astype(np.float32)
    edges = torch.from_numpy(edges_np)

    def map_pass():
        return net.map_pass(heights)[0]

    def index(pos, size):  # the engine's nearest-feature rule, in torch
        cell = torch.floor(pos.double() / a.resolution + 0.5)  # float64, as the engine
        u = torch.ceil((cell - offset - (rf - 1) / 2.0) / stride - 0.5)
        return u.clamp_(0, size - 1).long()

    conv_net = conv_layout(net)

    def head_linear(feats):
        c, h, w = feats.shape
        flat = index(edges[:, 0], h) * w + index(edges[:, 1], w)
        feature = feats.reshape(c, h * w).T[flat]
        return net.head(feature, edges)

    def head_conv(feats):
        c, h, w = feats.shape
        flat = index(edges[:, 0], h) * w + index(edges[:, 1], w)
        feature = feats.reshape(c, h * w)[:, flat][None, :, :, None]
        return conv_net.head(feature, edges)[0, :, :, 0].T

    # Both head layouts are timed; PyTorch is credited with the faster one.
    best = None
    for layout, head in (("linear", head_linear), ("conv1x1", head_conv)):
        times = {"map_pass": [], "head": [], "total": []}
        with torch.inference_mode():
            for i in range(a.repeats + 2):  # two warm-up runs
                t0 = time.perf_counter()
                feats = map_pass()
                t1 = time.perf_counter()
                out = head(feats)
                t2 = time.perf_counter()
                if i >= 2:
                    times["map_pass"].append(t1 - t0)
                    times["head"].append(t2 - t1)
                    times["total"].append(t2 - t0)
        result = {k: statistics.median(v) for k, v in times.items()}
        result["head_layout"] = layout
        if best is None or result["head"] < best["head"]:
            best = result
            if a.out:
                np.save(a.out, np.ascontiguousarray(out.numpy(), dtype=np.float32))
    print(json.dumps(best))


if __name__ == "__main__":
    main()
