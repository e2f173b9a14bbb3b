"""GraphNet: a torch.nn.Module built from a `stride.arch` layer graph, and the
receptive-field geometry and motion features the C++ engine shares."""

import math

import numpy as np
import torch
from torch import nn


class ZeroSumConv2d(nn.Conv2d):
    """A conv whose every (out, in) kernel sums to zero: the effective weight is
    the raw weight minus its spatial mean, so adding a constant to the input
    does not change the output."""

    def effective_weight(self):
        return self.weight - self.weight.mean(dim=(2, 3), keepdim=True)

    def forward(self, x):
        return self._conv_forward(x, self.effective_weight(), self.bias)


class Concat(nn.Module):
    def forward(self, *xs):
        return torch.cat(xs, dim=1)


class MotionFeatures(nn.Module):
    """ArtPlanner's 10 motion features; input [B, 6] edges. Computed in
    float64 for parity (the C++ engine computes them in double); `dtype`
    float32 is the fast path the benchmark peer uses."""

    dtype = torch.float64

    def forward(self, edges):
        return motion_features(edges, self.dtype)


def wrap_angle(a):
    """To (-pi, pi], as std::remainder then fixing -pi (C++ WrapAngle)."""
    two_pi = 2.0 * math.pi
    r = a - two_pi * torch.round(a / two_pi)  # round half to even, like remainder
    return torch.where(r <= -math.pi, r + two_pi, r)


def motion_features(edges, dtype=torch.float64):
    e = edges.to(dtype)
    dx = e[:, 3] - e[:, 0]
    dy = e[:, 4] - e[:, 1]
    dyaw = wrap_angle(e[:, 5] - e[:, 2])
    yaw = e[:, 2]
    f = torch.stack([dx, dy, torch.sqrt(dx * dx + dy * dy), torch.atan2(dy, dx), dyaw,
                     torch.cos(dyaw), torch.sin(dyaw), yaw, torch.cos(yaw), torch.sin(yaw)], dim=1)
    return f.to(torch.float32)


def _make_module(node):
    op = node["op"]
    if op == "conv2d":
        cls = ZeroSumConv2d if node.get("zero_sum", False) else nn.Conv2d
        return cls(node["in_channels"], node["out_channels"], tuple(node["kernel"]),
                   stride=tuple(node.get("stride", [1, 1])), padding=tuple(node.get("padding", [0, 0])),
                   dilation=tuple(node.get("dilation", [1, 1])), bias=node.get("bias", False))
    if op == "linear":
        return nn.Linear(node["in_features"], node["out_features"], bias=node.get("bias", False))
    if op == "batchnorm":
        return (nn.BatchNorm2d if node["_section"] == "map" else nn.BatchNorm1d)(
            node["channels"], eps=node.get("eps", 1e-5))
    if op == "relu":
        return nn.ReLU()
    if op == "leaky_relu":
        return nn.LeakyReLU(node.get("negative_slope", 0.01))
    if op == "elu":
        return nn.ELU(node.get("alpha", 1.0))
    if op == "sigmoid":
        return nn.Sigmoid()
    if op == "softplus":
        return nn.Softplus()
    if op == "tanh":
        return nn.Tanh()
    if op == "maxpool2d":
        return nn.MaxPool2d(tuple(node["kernel"]), stride=tuple(node.get("stride", node["kernel"])))
    if op == "avgpool2d":
        return nn.AvgPool2d(tuple(node["kernel"]), stride=tuple(node.get("stride", node["kernel"])))
    if op == "dropout":
        return nn.Dropout(node.get("p", 0.5))
    if op == "concat":
        return Concat()
    if op == "motion_features":
        return MotionFeatures()
    raise ValueError(f"unknown op '{op}' in node '{node['name']}'")


class GraphNet(nn.Module):
    """Runs the two sections of an arch: map_pass(heights [N,1,H,W]) -> features
    [N,C,h,w]; head(feature [B,C], edges [B,6]) -> [B,3] (time, energy
    normalised; risk)."""

    def __init__(self, arch):
        super().__init__()
        self.arch = arch
        self.layers = nn.ModuleDict()
        for section, key in (("map", "map_pass"), ("head", "edge_head")):
            for node in arch[key]["nodes"]:
                self.layers[node["name"]] = _make_module(dict(node, _section=section))

    def _run(self, nodes, values):
        for node in nodes:
            inputs = [node["input"]] if "input" in node else node["inputs"]
            values[node["name"]] = self.layers[node["name"]](*[values[i] for i in inputs])
        return values

    def map_pass(self, heights):
        a = self.arch["map_pass"]
        return self._run(a["nodes"], {a["input"]: heights})[a["output"]]

    def head(self, feature, edges):
        a = self.arch["edge_head"]
        v = self._run(a["nodes"], {"feature": feature, "edges": edges})
        out = a["outputs"]
        risk = 1.0 - v[out["success"]] if "success" in out else v[out["risk"]]
        return torch.cat([v[out["time"]], v[out["energy"]], risk], dim=1)

    def tensors(self):
        """The float tensors of a weights file: state_dict without 'layers.' and
        without num_batches_tracked; zero-sum kernels stored as effective."""
        out = {}
        for name, module in self.layers.items():
            for pname, t in module.state_dict().items():
                if pname == "num_batches_tracked":
                    continue
                if pname == "weight" and isinstance(module, ZeroSumConv2d):
                    t = module.effective_weight().detach()
                out[f"{name}.{pname}"] = t.detach().to(torch.float32).contiguous()
        return out

    def load_tensors(self, tensors):
        """Inverse of tensors() (effective zero-sum weights load as raw ones:
        their mean is already zero)."""
        state = {}
        for key in self.state_dict():
            name = key[len("layers."):]
            if name.endswith("num_batches_tracked"):
                state[key] = torch.tensor(0, dtype=torch.long)
            else:
                state[key] = torch.as_tensor(np.asarray(tensors[name]))
        self.load_state_dict(state)


def geometry(arch):
    """(receptive field, feature stride, offset) of the map pass output, as the
    C++ engine computes them."""
    stride, rf, offset = 1, 1, 0
    for node in arch["map_pass"]["nodes"]:
        if node["op"] == "conv2d":
            span = (node["kernel"][0] - 1) * node.get("dilation", [1, 1])[0] + 1
            rf += (span - 1) * stride
            offset -= node.get("padding", [0, 0])[0] * stride
            stride *= node.get("stride", [1, 1])[0]
        elif node["op"] in ("maxpool2d", "avgpool2d"):
            rf += (node["kernel"][0] - 1) * stride
            stride *= node.get("stride", node["kernel"])[0]
    return rf, stride, offset


def feature_index(pos, origin, resolution, rf, stride, offset, size):
    """Nearest feature index of positions (float64), clamped (C++ FeatureIndex)."""
    cell = np.floor((np.asarray(pos, dtype=np.float64) - origin) / resolution + 0.5)
    u = np.ceil((cell - offset - (rf - 1) / 2.0) / stride - 0.5)
    return np.clip(u, 0, size - 1).astype(np.int64)


def fold_batchnorm(net):
    """A copy of `net` for timing: each BatchNorm after a conv/linear folded
    into it (the C++ engine does the same at load)."""
    import copy
    folded = copy.deepcopy(net).eval()
    for section in ("map_pass", "edge_head"):
        for node in folded.arch[section]["nodes"]:
            if node["op"] != "batchnorm":
                continue
            prev = folded.layers[node["input"]] if node["input"] in folded.layers else None
            if not isinstance(prev, (nn.Conv2d, nn.Linear)) or isinstance(prev, ZeroSumConv2d):
                continue
            bn = folded.layers[node["name"]]
            k = bn.weight / torch.sqrt(bn.running_var + bn.eps)
            with torch.no_grad():
                shape = (-1,) + (1,) * (prev.weight.dim() - 1)
                prev.weight.mul_(k.reshape(shape))
                bias = prev.bias if prev.bias is not None else torch.zeros_like(bn.running_mean)
                new_bias = (bias - bn.running_mean) * k + bn.bias
                prev.bias = nn.Parameter(new_bias)
            folded.layers[node["name"]] = nn.Identity()
    return folded
