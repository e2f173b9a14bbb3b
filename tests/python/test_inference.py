"""weights/ (export.py, reference.py, the GraphNet architectures) and the
`stride infer` / `stride bench infer` commands against them."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
sys.path.insert(0, os.path.join(ROOT, "weights"))

torch = pytest.importorskip("torch")

from stride_weights import archs, safetensors_io  # noqa: E402
from stride_weights.graph_net import GraphNet, geometry  # noqa: E402

EXE = os.environ.get("STRIDE_EXE", "")
needs_exe = pytest.mark.skipif(not (EXE and os.path.exists(EXE)), reason="STRIDE_EXE not built")


_EXPORTED = {}


@pytest.fixture(scope="module")
def weights_dir(tmp_path_factory):
    return tmp_path_factory.mktemp("weights")


def export(tmp_path, arch, seed=3):
    """export.py's file for `arch` (written once per test module)."""
    key = (arch, seed)
    if key not in _EXPORTED or not _EXPORTED[key].exists():
        out = tmp_path / f"{arch}-{seed}.safetensors"
        subprocess.run([sys.executable, os.path.join(ROOT, "weights", "export.py"), "--arch", arch, "--random",
                        "--seed", str(seed), "--out", str(out)], check=True, capture_output=True)
        _EXPORTED[key] = out
    return _EXPORTED[key]


def write_map(path, heights, resolution=0.04, origin=(-1.5, 2.25)):
    np.savez(path, elevation=heights.astype(np.float32), resolution=np.float64(resolution),
             origin=np.asarray(origin, dtype=np.float64))


def test_artplanner_has_the_papers_parameter_count():
    def trainable(name):
        return sum(p.numel() for p in GraphNet(archs.get_arch(name)).parameters())
    assert trainable("artplanner") == 1035779
    assert trainable("artplanner_light") == 583767


def test_geometry_matches_artplanner():
    assert geometry(archs.get_arch("artplanner"))[:2] == (50, 2)
    assert geometry(archs.get_arch("artplanner_light"))[:2] == (50, 2)


def test_export_writes_metadata_and_a_consistent_reference(tmp_path, weights_dir):
    path = export(weights_dir, "artplanner_light")
    tensors, meta = safetensors_io.read(path)
    inp = json.loads(meta["stride.input"])
    assert inp["patch_size"] == 50 and inp["feature_stride"] == 2 and inp["heights"] == "raw"
    assert set(json.loads(meta["stride.normalization"])) == {"time_max", "energy_max"}
    assert json.loads(meta["stride.arch"])["name"] == "artplanner_light"
    assert "stride.provenance" in meta
    assert tensors["stride.check.output"].shape == (16, 3)
    assert not any(k.endswith("num_batches_tracked") for k in tensors)


def test_zero_sum_architecture_ignores_height_offsets():
    torch.manual_seed(0)
    net = GraphNet(archs.get_arch("stride_small")).eval()
    h = torch.randn(1, 1, 60, 60)
    with torch.no_grad():
        assert torch.allclose(net.map_pass(h), net.map_pass(h + 5.0), atol=1e-4)


@needs_exe
def test_stride_infer_matches_reference_py(tmp_path, weights_dir):
    weights = export(weights_dir, "artplanner")
    rng = np.random.default_rng(4)
    rows, cols = 73, 90
    heights = (0.3 * np.sin(np.arange(rows)[:, None] / 7.0) * np.cos(np.arange(cols)[None, :] / 5.0)
               + 0.02 * rng.random((rows, cols)))
    write_map(tmp_path / "map.npz", heights)
    starts = np.stack([rng.uniform(-1.5, -1.5 + 0.04 * rows, 500), rng.uniform(2.25, 2.25 + 0.04 * cols, 500)], 1)
    edges = np.concatenate([starts, rng.uniform(-3, 3, (500, 1)), starts + rng.uniform(-0.4, 0.4, (500, 2)),
                            rng.uniform(-3, 3, (500, 1))], 1).astype(np.float32)
    np.save(tmp_path / "edges.npy", edges)
    subprocess.run([EXE, "infer", "--weights", str(weights), "--map", str(tmp_path / "map.npz"), "--edges",
                    str(tmp_path / "edges.npy"), "--out", str(tmp_path / "costs.npy")], check=True)
    subprocess.run([sys.executable, os.path.join(ROOT, "weights", "reference.py"), "--weights", str(weights),
                    "--map", str(tmp_path / "map.npz"), "--edges", str(tmp_path / "edges.npy"), "--out",
                    str(tmp_path / "ref.npy")], check=True)
    got, ref = np.load(tmp_path / "costs.npy"), np.load(tmp_path / "ref.npy")
    assert got.shape == (500, 3) and got.dtype == np.float32
    scale = np.maximum(np.abs(ref), np.sqrt((ref ** 2).mean(0)))
    assert (np.abs(got - ref) / scale).max() < 1e-4
    assert (got[:, 2] >= 0).all() and (got[:, 2] <= 1).all()


@needs_exe
@pytest.mark.parametrize("damage", ["truncate", "header", "garbage"])
def test_stride_infer_rejects_bad_weights_with_exit_2(tmp_path, weights_dir, damage):
    weights = export(weights_dir, "stride_small")
    data = weights.read_bytes()
    bad = {"truncate": data[: len(data) // 2], "header": b"\xff" * 8 + data[8:], "garbage": b"hello world"}[damage]
    (tmp_path / "bad.safetensors").write_bytes(bad)
    write_map(tmp_path / "map.npz", np.zeros((60, 60)))
    np.save(tmp_path / "edges.npy", np.zeros((2, 6), np.float32))
    r = subprocess.run([EXE, "infer", "--weights", str(tmp_path / "bad.safetensors"), "--map",
                        str(tmp_path / "map.npz"), "--edges", str(tmp_path / "edges.npy"), "--out",
                        str(tmp_path / "c.npy")], capture_output=True, text=True)
    assert r.returncode == 2, r.stderr
    assert "bad.safetensors" in r.stderr


@needs_exe
def test_stride_infer_rejects_bad_edges_with_exit_2(tmp_path, weights_dir):
    weights = export(weights_dir, "stride_small")
    write_map(tmp_path / "map.npz", np.zeros((60, 60)))
    np.save(tmp_path / "edges.npy", np.zeros((2, 5), np.float32))
    r = subprocess.run([EXE, "infer", "--weights", str(weights), "--map", str(tmp_path / "map.npz"), "--edges",
                        str(tmp_path / "edges.npy"), "--out", str(tmp_path / "c.npy")], capture_output=True, text=True)
    assert r.returncode == 2 and "edges" in r.stderr


@needs_exe
def test_bench_infer_json_has_every_part():
    r = subprocess.run([EXE, "bench", "infer", "--arch", "artplanner_light", "--rows", "70", "--edges", "3000",
                        "--repeats", "1", "--json"], capture_output=True, text=True, check=True)
    out = json.loads(r.stdout)
    for part in ("map_pass", "head", "total"):
        assert out[part]["stride_s"] > 0 and out[part]["torch_s"] > 0
        assert out[part]["ratio"] == pytest.approx(out[part]["torch_s"] / out[part]["stride_s"])
    assert out["p999_output_error"] < 1e-4


@needs_exe
def test_bench_infer_bf16_reports_its_choice_and_the_fp32_comparison():
    r = subprocess.run([EXE, "bench", "infer", "--arch", "artplanner_light", "--rows", "70", "--edges", "3000",
                        "--repeats", "1", "--precision", "bf16", "--json"], capture_output=True, text=True,
                       check=True)
    out = json.loads(r.stdout)
    precision = out["precision"]
    assert precision["asked"] == "bf16" and precision["used"] in ("bf16", "fp32") and precision["note"]
    for part in ("map_pass", "head", "total"):
        low = out["bf16"][part]
        assert low["speedup"] == pytest.approx(low["fp32_s"] / low["stride_s"])
    errors = out["bf16"]["vs_fp32"]
    if precision["used"] == "fp32":  # no AVX512-BF16 here: the same fp32 bits
        assert "fp32 used" in precision["note"] and max(errors.values()) == 0
    else:
        assert 0 < max(errors.values()) < 5e-2
    assert out["p999_output_error"] < 1e-4  # the fp32 model against PyTorch, unchanged


@needs_exe
def test_precision_other_than_fp32_or_bf16_is_exit_2():
    for args in (["bench", "infer", "--precision", "fp16"],
                 ["infer", "--weights", "w", "--map", "m", "--edges", "e", "--out", "o", "--precision", "fp16"]):
        r = subprocess.run([EXE] + args, capture_output=True, text=True)
        assert r.returncode == 2 and "fp16" in r.stderr, r.stderr


@needs_exe
def test_stride_infer_rejects_unknown_cells_with_exit_2(tmp_path, weights_dir):
    weights = export(weights_dir, "stride_small")
    heights = np.zeros((60, 60))
    heights[10, 12] = np.nan
    write_map(tmp_path / "map.npz", heights)
    np.save(tmp_path / "edges.npy", np.zeros((2, 6), np.float32))
    r = subprocess.run([EXE, "infer", "--weights", str(weights), "--map", str(tmp_path / "map.npz"), "--edges",
                        str(tmp_path / "edges.npy"), "--out", str(tmp_path / "c.npy")], capture_output=True, text=True)
    assert r.returncode == 2 and "inpaint" in r.stderr


def test_reference_py_normalized_matches_si_output(tmp_path, weights_dir):
    weights = export(weights_dir, "artplanner_light")
    write_map(tmp_path / "map.npz", 0.1 * np.random.default_rng(0).random((64, 70)))
    edges = np.array([[-1.0, 3.0, 0.1, -0.8, 3.1, 0.5], [-0.5, 3.5, -2.0, -0.6, 3.2, 2.9]], np.float32)
    np.save(tmp_path / "edges.npy", edges)
    base = [sys.executable, os.path.join(ROOT, "weights", "reference.py"), "--weights", str(weights), "--map",
            str(tmp_path / "map.npz"), "--edges", str(tmp_path / "edges.npy")]
    subprocess.run(base + ["--out", str(tmp_path / "si.npy")], check=True)
    subprocess.run(base + ["--out", str(tmp_path / "n.npy"), "--normalized"], check=True)
    si, n = np.load(tmp_path / "si.npy"), np.load(tmp_path / "n.npy")
    norm = json.loads(safetensors_io.read(weights)[1]["stride.normalization"])
    np.testing.assert_allclose(si[:, 0], n[:, 0] * norm["time_max"], rtol=1e-6)
    np.testing.assert_allclose(si[:, 1], n[:, 1] * norm["energy_max"], rtol=1e-6)
    np.testing.assert_array_equal(si[:, 2], n[:, 2])
