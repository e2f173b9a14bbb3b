"""Weights files <-> GraphNet, and the cost query both sides compute."""

import json

import numpy as np
import torch

from . import safetensors_io
from .graph_net import GraphNet, feature_index, geometry

CHECK_PREFIX = "stride.check."


class LoadedModel:
    def __init__(self, path):
        tensors, meta = safetensors_io.read(path)
        self.arch = json.loads(meta["stride.arch"])
        self.input = json.loads(meta["stride.input"])
        self.normalization = json.loads(meta["stride.normalization"])
        self.check = {k[len(CHECK_PREFIX):]: v for k, v in tensors.items() if k.startswith(CHECK_PREFIX)}
        self.net = GraphNet(self.arch)
        self.net.load_tensors({k: v for k, v in tensors.items() if not k.startswith(CHECK_PREFIX)})
        self.net.eval()


def reference_height(heights, input_meta):
    """What the engine subtracts from a whole map before its map pass
    (CostModel::ReferenceHeight): the lower median of its finite cells
    (element (n - 1) // 2 in order) where stride.input's "reference" is
    "map_median" or its "heights" are "relative", else 0."""
    reference = input_meta.get("reference", "none")
    if reference not in ("none", "map_median"):
        raise ValueError(f"stride.input: unknown reference '{reference}'")
    if reference == "none" and input_meta.get("heights") != "relative":
        return np.float32(0.0)
    flat = np.asarray(heights, dtype=np.float32).ravel()
    flat = flat[np.isfinite(flat)]
    if flat.size == 0:
        return np.float32(0.0)
    return np.float32(np.partition(flat, (flat.size - 1) // 2)[(flat.size - 1) // 2])


def query(net, arch, heights, resolution, origin, edges, input_meta=None):
    """Normalised [B, 3] outputs (time/time_max, energy/energy_max, risk) and
    the feature map, for a float32 height array and float32 edges [B, 6].
    With `input_meta` (stride.input), the map's reference height comes off
    first, as the engine's whole-map pass does (stride infer, the planner)."""
    rf, stride, offset = geometry(arch)
    heights = np.ascontiguousarray(heights, dtype=np.float32)
    if input_meta is not None:
        heights = heights - reference_height(heights, input_meta)
    with torch.no_grad():
        feats = net.map_pass(torch.from_numpy(np.ascontiguousarray(heights, dtype=np.float32))[None, None])[0]
        edges = np.asarray(edges, dtype=np.float32).reshape(-1, 6)
        u = feature_index(edges[:, 0].astype(np.float64), origin[0], resolution, rf, stride, offset, feats.shape[1])
        v = feature_index(edges[:, 1].astype(np.float64), origin[1], resolution, rf, stride, offset, feats.shape[2])
        feature = feats[:, torch.from_numpy(u), torch.from_numpy(v)].T.contiguous()
        out = net.head(feature, torch.from_numpy(edges))
    return out.numpy().astype(np.float32), feats.numpy()
