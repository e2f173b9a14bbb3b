"""Map files written by stride load with numpy, and numpy-written maps load in stride."""
import json
import os
import subprocess

import numpy as np
import pytest

STRIDE = os.environ.get("STRIDE_EXE", "stride")


def run(*args):
    return subprocess.run([STRIDE, *map(str, args)], capture_output=True, text=True)


def test_stride_terrain_map_loads_with_numpy(tmp_path):
    out, png = tmp_path / "t.npz", tmp_path / "t.png"
    r = run("terrain", "--type", "stairs", "--difficulty", "0.5", "--seed", "1", "--out", out, "--png", png)
    assert r.returncode == 0, r.stderr
    with np.load(out) as m:
        assert set(m.files) >= {"elevation", "resolution", "origin", "steppable"}
        assert m["elevation"].dtype == np.float32 and m["elevation"].shape == (200, 200)
        assert m["resolution"].dtype == np.float64 and m["resolution"].shape == ()
        assert float(m["resolution"]) == pytest.approx(0.04)
        assert m["origin"].dtype == np.float64 and m["origin"].shape == (2,)
        assert m["steppable"].shape == (200, 200)
        assert set(np.unique(m["steppable"])) <= {0.0, 1.0}
        # Stairs: risers of 0.05 + 0.18 * 0.5 = 0.14 m between neighbouring cells.
        jumps = np.abs(np.diff(m["elevation"], axis=0)).max()
        assert jumps == pytest.approx(0.14, abs=1e-5)
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_numpy_written_map_loads_in_stride(tmp_path):
    path = tmp_path / "np.npz"
    elevation = np.arange(12, dtype=np.float64).reshape(3, 4) * 0.1
    elevation[1, 2] = np.nan
    np.savez(path, elevation=elevation, resolution=np.float64(0.05), origin=np.array([1.0, -2.0]),
             foothold=np.ones((3, 4), dtype=np.uint8))
    r = run("map", "info", path, "--json")
    assert r.returncode == 0, r.stderr
    info = json.loads(r.stdout)
    assert (info["rows"], info["cols"]) == (3, 4)
    assert info["resolution"] == pytest.approx(0.05)
    assert info["origin"] == pytest.approx([1.0, -2.0])
    assert info["unknown_cells"] == 1
    assert info["elevation_range"] == pytest.approx([0.0, 1.1], abs=1e-6)
    assert info["layers"]["foothold"]["mean"] == pytest.approx(1.0)


def test_compressed_numpy_map_and_missing_field(tmp_path):
    good = tmp_path / "c.npz"
    np.savez_compressed(good, elevation=np.zeros((5, 5), np.float32), resolution=0.04, origin=np.zeros(2))
    assert run("map", "info", good).returncode == 0
    bad = tmp_path / "bad.npz"
    np.savez(bad, elevation=np.zeros((5, 5), np.float32), origin=np.zeros(2))
    r = run("map", "info", bad)
    assert r.returncode == 2
    assert "resolution" in r.stderr
