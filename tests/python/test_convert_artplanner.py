"""weights/convert_artplanner.py: ArtPlanner's published networks (full and light), as a replica of
their modules with random weights, converted and run by the C++ engine, against the replica itself."""
import math
import os
import subprocess
import sys

import numpy as np
import pytest
import torch
from torch import nn
from torch.nn import functional as F

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
sys.path.insert(0, os.path.join(ROOT, "weights"))
import export  # noqa: E402
from stride_weights.graph_net import feature_index  # noqa: E402

EXE = os.environ.get("STRIDE_EXE", "stride")
CONVERT = os.path.join(ROOT, "weights", "convert_artplanner.py")


class ArtPlannerReplica(nn.Module):
    """ArtPlanner's motion-cost network as its state dict and forward pass define it: module
    names, shapes, 1x1 convolutions in the head, LeakyReLU(0.3), ReLU/ReLU/sigmoid outputs."""

    def __init__(self, c1, c2, trunk, branches):
        super().__init__()

        def conv(name, cin, cout, k, bias=False):
            setattr(self, name, nn.Conv2d(cin, cout, k, bias=bias))
            if not bias:
                setattr(self, name + "_bn", nn.BatchNorm2d(cout))

        conv("init_conv1", 1, c1, 3)
        conv("init_conv2", c1, c1, 3)
        conv("init_conv3", c1, c2, 3)
        conv("init_conv4", c2, c2, 3)
        conv("init_conv5", c2, c2, 3)
        conv("init_flatten", c2, c2, 15)
        self.init_dropout = nn.Dropout(0.5)
        conv("tar0_conv1", 10, 16, 1)
        conv("out0_conv1", c2 + 16, trunk, 1)
        for k, width in enumerate(branches, start=1):
            conv(f"out1_conv{k}", trunk, width, 1)
            conv(f"out2_conv{k}", width, 1, 1, bias=True)

    def cnn(self, x):
        lrelu = lambda t: F.leaky_relu(t, 0.3)  # noqa: E731
        x = self.init_conv1_bn(self.init_conv1(x))
        x = F.max_pool2d(lrelu(self.init_conv2_bn(self.init_conv2(x))), 2, 2)
        x = lrelu(self.init_conv3_bn(self.init_conv3(x)))
        x = F.max_pool2d(lrelu(self.init_conv4_bn(self.init_conv4(x))), 3, 1)
        x = lrelu(self.init_conv5_bn(self.init_conv5(x)))
        return self.init_dropout(lrelu(self.init_flatten_bn(self.init_flatten(x))))

    def fc(self, features, target):
        """features [B, C, 1, 1]; target [B, 4, 1, 1]: dx, dy, dyaw, start yaw (map frame)."""
        dx, dy, dyaw, yaw = target[:, 0], target[:, 1], target[:, 2], target[:, 3]
        dyaw = torch.where(dyaw > math.pi, dyaw - 2 * math.pi, dyaw)
        dyaw = torch.where(dyaw < -math.pi, dyaw + 2 * math.pi, dyaw)
        info = torch.stack([dx, dy, torch.sqrt(dx * dx + dy * dy), torch.atan2(dy, dx), dyaw, torch.cos(dyaw),
                            torch.sin(dyaw), yaw, torch.cos(yaw), torch.sin(yaw)], dim=1)
        x = torch.cat([features, self.tar0_conv1_bn(self.tar0_conv1(info))], dim=1)
        x = F.leaky_relu(self.out0_conv1_bn(self.out0_conv1(x)), 0.3)
        out = []
        for k in (1, 2, 3):
            b = F.leaky_relu(getattr(self, f"out1_conv{k}_bn")(getattr(self, f"out1_conv{k}")(x)), 0.3)
            out.append(getattr(self, f"out2_conv{k}")(b))
        return F.relu(out[0]), F.relu(out[1]), torch.sigmoid(out[2])  # energy, time, success


VARIANTS = {"full": (32, 64, 64, (32, 32, 32), 1035779), "light": (24, 48, 48, (24, 24, 36), 583767)}


def random_replica(variant, seed):
    c1, c2, trunk, branches, _ = VARIANTS[variant]
    torch.manual_seed(seed)
    net = ArtPlannerReplica(c1, c2, trunk, branches)
    rng = np.random.default_rng(seed)
    # BatchNorm statistics from random maps, so every layer sees unit-scale activations.
    for m in net.modules():
        if isinstance(m, nn.BatchNorm2d):
            m.momentum = None
    net.train()
    with torch.no_grad():
        for _ in range(2):
            feats = net.cnn(torch.from_numpy(export.random_map(rng, 80, 80))[None, None])
            f = feats.flatten(2)[0].T[:, :, None, None]
            t = torch.from_numpy(rng.uniform(-1, 1, (f.shape[0], 4, 1, 1)).astype(np.float32))
            net.fc(f, t)
        for m in net.modules():
            if isinstance(m, nn.BatchNorm2d):
                m.weight.uniform_(0.6, 1.4)
                m.bias.normal_(0.0, 0.2)
        for k in (1, 2, 3):  # outputs mostly active, so ReLUs and sigmoid are tested
            getattr(net, f"out2_conv{k}").bias.add_(0.5)
    return net.eval()


@pytest.mark.parametrize("variant", ["full", "light"])
def test_converted_network_in_the_engine_matches_the_replica(variant, tmp_path):
    net = random_replica(variant, seed=7)
    assert sum(p.numel() for p in net.parameters()) == VARIANTS[variant][4]
    pt = tmp_path / "artplanner.pt"
    torch.save(net.state_dict(), pt)
    weights = tmp_path / "w.safetensors"
    r = subprocess.run([sys.executable, CONVERT, str(pt), str(weights)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr

    rng = np.random.default_rng(11)
    rows, cols, res, origin = 90, 84, 0.04, np.array([-1.0, 0.5])
    heights = export.random_map(rng, rows, cols) + 0.3  # raw heights: an offset matters here
    np.savez(tmp_path / "map.npz", elevation=heights, resolution=np.float64(res), origin=origin)
    n = 400
    sx = origin[0] + rng.uniform(0, (rows - 1) * res, n)
    sy = origin[1] + rng.uniform(0, (cols - 1) * res, n)
    d, a = rng.uniform(0, 0.5, n), rng.uniform(-np.pi, np.pi, n)
    edges = np.stack([sx, sy, rng.uniform(-np.pi, np.pi, n), sx + d * np.cos(a), sy + d * np.sin(a),
                      rng.uniform(-np.pi, np.pi, n)], 1).astype(np.float32)
    np.save(tmp_path / "edges.npy", edges)
    r = subprocess.run([EXE, "infer", "--weights", str(weights), "--map", str(tmp_path / "map.npz"), "--edges",
                        str(tmp_path / "edges.npy"), "--out", str(tmp_path / "costs.npy")],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    costs = np.load(tmp_path / "costs.npy")

    # A converted network declares stride.input reference map_median: a whole
    # map goes in less its lower median (ArtPlanner ran on maps near the robot).
    flat = heights.astype(np.float32).ravel()
    median = np.partition(flat, (flat.size - 1) // 2)[(flat.size - 1) // 2]
    with torch.no_grad():
        feats = net.cnn(torch.from_numpy((heights.astype(np.float32) - median).astype(np.float32))[None, None])[0]
        _, h, w = feats.shape
        e64 = edges.astype(np.float64)
        u = feature_index(e64[:, 0], origin[0], res, 50, 2, 0, h)
        v = feature_index(e64[:, 1], origin[1], res, 50, 2, 0, w)
        f = feats[:, torch.from_numpy(u), torch.from_numpy(v)].T[:, :, None, None]
        target = np.stack([e64[:, 3] - e64[:, 0], e64[:, 4] - e64[:, 1], e64[:, 5] - e64[:, 2], e64[:, 2]], 1)
        energy, time, success = net.fc(f, torch.from_numpy(target.astype(np.float32))[:, :, None, None])
    expected = np.stack([time.flatten().numpy(), energy.flatten().numpy(), 1 - success.flatten().numpy()], 1)
    assert (expected[:, :2] > 0).mean() > 0.3 and np.ptp(expected[:, 2]) > 0.1  # outputs not degenerate
    np.testing.assert_allclose(costs, expected, rtol=1e-4, atol=1e-4)


def test_bad_inputs_are_exit_two(tmp_path):
    def convert(*args):
        return subprocess.run([sys.executable, CONVERT, *map(str, args)], capture_output=True, text=True)

    r = convert(tmp_path / "missing.pt", tmp_path / "w.safetensors")
    assert r.returncode == 2 and "no such file" in r.stderr
    (tmp_path / "junk.pt").write_bytes(b"not a torch file")
    r = convert(tmp_path / "junk.pt", tmp_path / "w.safetensors")
    assert r.returncode == 2 and "not a PyTorch file" in r.stderr
    torch.save({"conv.weight": torch.zeros(3, 3)}, tmp_path / "other.pt")
    r = convert(tmp_path / "other.pt", tmp_path / "w.safetensors")
    assert r.returncode == 2 and "not an ArtPlanner" in r.stderr
    state = random_replica("light", 1).state_dict()
    del state["out2_conv3.bias"]
    torch.save(state, tmp_path / "cut.pt")
    r = convert(tmp_path / "cut.pt", tmp_path / "w.safetensors")
    assert r.returncode == 2 and "missing 'out2_conv3.bias'" in r.stderr
    state = random_replica("full", 1).state_dict()
    state["out0_conv1.weight"] = torch.zeros(64, 81, 1, 1)
    torch.save(state, tmp_path / "shape.pt")
    r = convert(tmp_path / "shape.pt", tmp_path / "w.safetensors")
    assert r.returncode == 2 and "out0_conv1.weight" in r.stderr and "expects" in r.stderr
    r = convert(tmp_path / "shape.pt", tmp_path / "w.bin")
    assert r.returncode == 2 and ".safetensors" in r.stderr
