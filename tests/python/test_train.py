"""weights/train.py: trains on a stride dataset, exports weights the C++ engine loads, refuses bad data."""
import json
import os
import subprocess
import sys

import numpy as np
import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
sys.path.insert(0, os.path.join(ROOT, "weights"))
STRIDE = os.environ.get("STRIDE_EXE", "stride")
TRAIN = os.path.join(ROOT, "weights", "train.py")


def make_dataset(tmp_path, name, samples=32, patch=50, stride=2):
    config = tmp_path / f"{name}.yaml"
    config.write_text(f"""datagen:
  seed: 9
  samples: {samples}
  chunk_size: 8
  trials: 2
  robot: {ROOT}/configs/robots/anymal_c.yaml
  rollout: {ROOT}/configs/rollout.yaml
  terrain:
    config: {ROOT}/configs/terrain.yaml
    samples_per_terrain: 2
    mix: {{flat: 1, rough: 1, steps: 1}}
  patch:
    size: {patch}
    feature_stride: {stride}
""")
    out = tmp_path / name
    r = subprocess.run([STRIDE, "datagen", "--config", str(config), "--out", str(out), "--quiet"],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    return out


def train(*args):
    return subprocess.run([sys.executable, TRAIN, *map(str, args)], capture_output=True, text=True)


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    return make_dataset(tmp_path_factory.mktemp("train"), "d")


def test_trains_exports_and_the_engine_loads_it(dataset, tmp_path):
    out = tmp_path / "w.safetensors"
    r = train("--data", dataset, "--arch", "artplanner_light", "--out", out, "--epochs", 2, "--batch", 16)
    assert r.returncode == 0, r.stderr
    assert "epoch 2/2" in r.stderr and "ETA" in r.stderr
    report = json.loads((tmp_path / "w.report.json").read_text())
    assert len(report["history"]) == 2 and report["provenance"]["datasets"][0]["samples"] == 32
    assert report["provenance"]["datasets"][0]["config_hash"] == json.loads((dataset / "manifest.json").read_text())["config_hash"]
    assert report["normalization"]["time_max"] > 0
    edges = tmp_path / "e.npy"
    np.save(edges, np.array([[0, 0, 0, 0.4, 0.1, 0.5], [1, 1, 2, 1.2, 0.8, 1.0]], np.float32))
    m = tmp_path / "m.npz"
    subprocess.run([STRIDE, "terrain", "--type", "rough", "--seed", "1", "--out", str(m)], check=True, capture_output=True)
    costs = tmp_path / "c.npy"
    r = subprocess.run([STRIDE, "infer", "--weights", str(out), "--map", str(m), "--edges", str(edges), "--out", str(costs)],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    c = np.load(costs)
    assert c.shape == (2, 3) and np.all((c[:, 2] >= 0) & (c[:, 2] <= 1))


def test_split_keeps_every_terrain_on_one_side():
    from train import split_by_terrain
    terrain = np.repeat(np.arange(200, dtype=np.uint32), 8)
    source = np.zeros_like(terrain, dtype=np.int32)
    val = split_by_terrain(terrain, source, 0.2, 0)
    for t in np.unique(terrain):
        assert len(set(val[terrain == t])) == 1
    assert 0.1 < val.mean() < 0.3


def test_bad_data_is_a_clear_error(dataset, tmp_path):
    r = train("--data", tmp_path / "nothing", "--arch", "artplanner_light", "--out", tmp_path / "w.safetensors")
    assert r.returncode == 2 and "manifest.json" in r.stderr
    other = make_dataset(tmp_path, "p41", samples=8, patch=41, stride=4)
    r = train("--data", other, "--arch", "artplanner_light", "--out", tmp_path / "w.safetensors")
    assert r.returncode == 2 and "receptive field" in r.stderr
    broken = tmp_path / "broken"
    subprocess.run(["cp", "-r", str(dataset), str(broken)], check=True)
    os.remove(broken / "chunks" / "chunk-0000001.npz")
    r = train("--data", broken, "--arch", "artplanner_light", "--out", tmp_path / "w.safetensors")
    assert r.returncode == 2 and "missing" in r.stderr


def test_evaluate_scores_weights_against_the_baseline(dataset, tmp_path):
    out = tmp_path / "w.safetensors"
    assert train("--data", dataset, "--arch", "artplanner_light", "--out", out, "--epochs", 1, "--batch", 16).returncode == 0
    r = subprocess.run([STRIDE, "evaluate", "--weights", str(out), "--data", str(dataset), "--json"],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    result = json.loads(r.stdout)
    for block in (result, result["baseline"]):
        assert block["samples"] == 32
        assert set(block) >= {"risk_auroc", "risk_brier", "time_r2", "energy_r2", "per_type"}
        assert 0 <= block["risk_brier"] <= 1
    assert set(result["per_type"]) <= {"flat", "rough", "steps"}
    other = tmp_path / "small.safetensors"
    subprocess.run([sys.executable, os.path.join(ROOT, "weights", "export.py"), "--arch", "stride_small", "--random",
                    "--out", str(other)], check=True, capture_output=True)
    r = subprocess.run([STRIDE, "evaluate", "--weights", str(other), "--data", str(dataset)], capture_output=True, text=True)
    assert r.returncode == 2 and "receptive field" in r.stderr


def test_stride_net_has_artplanners_window_at_a_tenth_of_the_operations():
    from stride_weights import archs
    from stride_weights.graph_net import GraphNet, geometry
    import torch
    net_arch, ap = archs.get_arch("stride_net"), archs.get_arch("artplanner")
    assert geometry(net_arch) == geometry(ap) == (50, 2, 0)
    assert archs.map_pass_flops(net_arch) <= archs.map_pass_flops(ap) / 10
    # Zero-sum first kernel: a constant added to the map changes nothing.
    net = GraphNet(net_arch).eval()
    h = torch.randn(1, 1, 60, 60)
    with torch.no_grad():
        assert torch.allclose(net.map_pass(h), net.map_pass(h + 3.25), atol=1e-5)
