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


def query(net, arch, heights, resolution, origin, edges):
    """Normalised [B, 3] outputs (time/time_max, energy/energy_max, risk) and
    the feature map, for a float32 height array and float32 edges [B, 6]."""
    rf, stride, offset = geometry(arch)
    with torch.no_grad():
        feats = net.map_pass(torch.from_numpy(np.ascontiguousarray(heights, dtype=np.float32))[None, None])[0]
        edges = np.asarray(edges, dtype=np.float32).reshape(-1, 6)
        u = feature_index(edges[:, 0].astype(np.float64), origin[0], resolution, rf, stride, offset, feats.shape[1])
        v = feature_index(edges[:, 1].astype(np.float64), origin[1], resolution, rf, stride, offset, feats.shape[2])
        feature = feats[:, torch.from_numpy(u), torch.from_numpy(v)].T.contiguous()
        out = net.head(feature, torch.from_numpy(edges))
    return out.numpy().astype(np.float32), feats.numpy()
