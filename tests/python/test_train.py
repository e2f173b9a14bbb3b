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


def make_dataset(tmp_path, name, samples=32, patch=50, stride=2, resolution=None):
    config = tmp_path / f"{name}.yaml"
    terrain = os.path.join(ROOT, "configs", "terrain.yaml")
    if resolution is not None:
        text = open(terrain).read().replace("resolution: 0.04", f"resolution: {resolution}")
        terrain = tmp_path / f"{name}_terrain.yaml"
        terrain.write_text(text)
    config.write_text(f"""datagen:
  seed: 9
  samples: {samples}
  chunk_size: 8
  trials: 2
  robot: {ROOT}/configs/robots/anymal_c.yaml
  rollout: {ROOT}/configs/rollout.yaml
  terrain:
    config: {terrain}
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
    assert result["precision"] == {"asked": "fp32", "used": "fp32", "note": ""}
    assert result["baseline"]["fitted_on"] == "evaluated data"
    for block in (result, result["baseline"]):
        assert 0 <= block["risk_ece"] <= 1
    motions = {m["motion"]: m for m in result["flat_motions"]}
    assert set(motions) == {"straight 0.25 m", "straight 0.5 m", "sideways 0.5 m", "turn 90 deg", "turn 180 deg"}
    assert all(0 <= m["risk"] <= 1 and m["time"] >= 0 for m in motions.values())
    # The baseline fitted on other data (a training set) scores differently
    # here, and the network's figures do not change.
    train_set = make_dataset(tmp_path, "t", samples=16)
    r = subprocess.run([STRIDE, "evaluate", "--weights", str(out), "--data", str(dataset), "--train", str(train_set),
                        "--json"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    fitted = json.loads(r.stdout)
    assert fitted["baseline"]["fitted_on"] == str(train_set) and fitted["baseline"]["fitted_samples"] == 16
    assert fitted["risk_auroc"] == result["risk_auroc"] and fitted["risk_ece"] == result["risk_ece"]
    assert fitted["baseline"]["risk_brier"] != result["baseline"]["risk_brier"]
    r = subprocess.run([STRIDE, "evaluate", "--weights", str(out), "--data", str(dataset), "--train",
                        str(tmp_path / "nothing")], capture_output=True, text=True)
    assert r.returncode == 2 and "nothing" in r.stderr
    other = tmp_path / "small.safetensors"
    subprocess.run([sys.executable, os.path.join(ROOT, "weights", "export.py"), "--arch", "stride_small", "--random",
                    "--out", str(other)], check=True, capture_output=True)
    r = subprocess.run([STRIDE, "evaluate", "--weights", str(other), "--data", str(dataset)], capture_output=True, text=True)
    assert r.returncode == 2 and "receptive field" in r.stderr


def test_evaluate_refuses_bad_data_naming_the_problem(dataset, tmp_path):
    weights = tmp_path / "w.safetensors"
    subprocess.run([sys.executable, os.path.join(ROOT, "weights", "export.py"), "--arch", "stride_net", "--random",
                    "--out", str(weights)], check=True, capture_output=True)

    def evaluate(data):
        return subprocess.run([STRIDE, "evaluate", "--weights", str(weights), "--data", str(data)],
                              capture_output=True, text=True)

    broken = tmp_path / "broken"
    subprocess.run(["cp", "-r", str(dataset), str(broken)], check=True)
    os.remove(broken / "chunks" / "chunk-0000002.npz")
    r = evaluate(broken)
    assert r.returncode == 2 and "chunk-0000002.npz" in r.stderr and "missing" in r.stderr
    r = evaluate(tmp_path / "nothing")
    assert r.returncode == 2 and "manifest.json" in r.stderr
    # Data at 5 cm: the weights (and the architecture in training) are for 4 cm.
    coarse = make_dataset(tmp_path, "coarse", samples=4, resolution=0.05)
    r = evaluate(coarse)
    assert r.returncode == 2 and "resolution 0.05" in r.stderr and "0.04" in r.stderr
    r = train("--data", coarse, "--arch", "stride_net", "--out", tmp_path / "c.safetensors")
    assert r.returncode == 2 and "resolution 0.05" in r.stderr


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


def test_augmentation_turns_and_mirrors_patch_and_edge_together():
    import torch
    import train as train_module

    p = 50
    patch = torch.zeros(64, 1, p, p)
    patch[:, 0, 40, 30] = 1.0  # a bump at (+15.5, +5.5) cells from the patch centre
    start = torch.tensor([[1.0, 2.0, 0.3]]).repeat(64, 1)
    goal = torch.tensor([[1.4, 2.1, -2.0]]).repeat(64, 1)
    a_patch, a_start, a_goal = train_module.augment(patch, start, goal, np.random.default_rng(3))

    def frame(pt, s, g):
        i, j = np.unravel_index(int(np.argmax(pt[0].numpy())), (p, p))
        bump = np.array([i - (p - 1) / 2, j - (p - 1) / 2])
        d = (g[:2] - s[:2]).numpy()
        return bump, d, float(s[2]), float(g[2])

    b0, d0, ys0, ye0 = frame(patch[0], start[0], goal[0])
    seen = set()
    for k in range(64):
        b, d, ys, ye = frame(a_patch[k], a_start[k], a_goal[k])
        assert np.allclose(a_start[k, :2].numpy(), start[0, :2].numpy())
        assert np.linalg.norm(b) == pytest.approx(np.linalg.norm(b0))
        assert np.dot(b, d) == pytest.approx(np.dot(b0, d0), abs=1e-5)
        cross, cross0 = b[0] * d[1] - b[1] * d[0], b0[0] * d0[1] - b0[1] * d0[0]
        mirror = np.sign(cross) != np.sign(cross0)
        assert abs(cross) == pytest.approx(abs(cross0), abs=1e-5)
        # Yaws keep their angle to the bump (negated under the mirror), wrapped to (-pi, pi].
        sign = -1 if mirror else 1
        for y, y0 in ((ys, ys0), (ye, ye0)):
            rel, rel0 = y - np.arctan2(b[1], b[0]), sign * (y0 - np.arctan2(b0[1], b0[0]))
            assert np.cos(rel - rel0) == pytest.approx(1.0, abs=1e-5)
            assert -np.pi < y <= np.pi
        seen.add((tuple(np.round(b, 1)), bool(mirror)))
    assert len(seen) == 8  # all eight symmetries drawn


def test_engine_on_dataset_patches_matches_pytorch(dataset, tmp_path):
    """`stride evaluate --predictions` (C++) against reference.py --data (PyTorch), the shipped weights."""
    shipped = os.path.join(ROOT, "weights", "motion_cost.safetensors")
    cpp, ref = tmp_path / "cpp.npy", tmp_path / "ref.npy"
    r = subprocess.run([STRIDE, "evaluate", "--weights", shipped, "--data", str(dataset), "--json",
                        "--predictions", str(cpp)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    r = subprocess.run([sys.executable, os.path.join(ROOT, "weights", "reference.py"), "--weights", shipped,
                        "--data", str(dataset), "--out", str(ref), "--normalized"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    a, b = np.load(cpp), np.load(ref)
    assert a.shape == b.shape == (32, 3)
    from stride_weights import safetensors_io
    norm = json.loads(safetensors_io.read(shipped)[1]["stride.normalization"])
    a[:, 0] /= norm["time_max"]
    a[:, 1] /= norm["energy_max"]
    np.testing.assert_allclose(a, b, atol=1e-4, rtol=0)


def test_auroc_against_the_pairwise_definition():
    from train import auroc
    rng = np.random.default_rng(0)
    score = np.round(rng.random(300), 1)  # many ties
    pos = rng.random(300) < 0.4
    pairs = [(1.0 if a > b else 0.5 if a == b else 0.0) for a in score[pos] for b in score[~pos]]
    assert auroc(score, pos) == pytest.approx(np.mean(pairs))
    assert auroc(score, np.zeros(300, bool)) is None
