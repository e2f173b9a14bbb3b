"""`stride plan` end to end with a real (random-weights) cost network."""
import json
import os
import subprocess

import numpy as np
import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
STRIDE = os.environ.get("STRIDE_EXE", "stride")


def run(*args):
    return subprocess.run([STRIDE, *map(str, args)], capture_output=True, text=True, cwd=ROOT)


def test_plan_on_flat_ground_writes_path_json_and_png(small_weights, tmp_path):
    m = tmp_path / "flat.npz"
    assert run("terrain", "--type", "flat", "--seed", "1", "--out", m).returncode == 0
    config = tmp_path / "planner.yaml"
    config.write_text("planner:\n  cost:\n    risk_threshold: 1.0\n  sampling:\n    max_vertices: 1500\n")
    out, png = tmp_path / "path.json", tmp_path / "plan.png"
    r = run("plan", "--weights", small_weights, "--map", m, "--start", "-2,0,0", "--goal", "2,1,1.5", "--config", config,
            "--out", out, "--png", png, "--seed", "4")
    assert r.returncode == 0, r.stderr
    result = json.loads(out.read_text())
    assert result["status"] == "success"
    assert len(result["edges"]) == len(result["path"]) - 1 >= 8
    for key in ("x", "y", "z", "roll", "pitch", "yaw"):
        assert key in result["path"][0]
    assert result["path"][0]["x"] == pytest.approx(-2, abs=0.25)
    assert result["path"][-1]["y"] == pytest.approx(1, abs=0.55)
    for e in result["edges"]:
        assert set(e) >= {"time", "energy", "risk", "cost"} and 0 <= e["risk"] <= 1
    assert result["max_risk"] == pytest.approx(max(e["risk"] for e in result["edges"]))
    assert result["cost"] <= result["cost_before_refinement"] + 1e-9
    stats = result["stats"]
    for key in ("vertices", "edges", "pruned", "processing_s", "sampling_s", "cost_query_s", "search_s", "refine_s",
                "total_s"):
        assert key in stats
    assert png.read_bytes()[:4] == b"\x89PNG"
    # Same seed, same path.
    out2 = tmp_path / "path2.json"
    run("plan", "--weights", small_weights, "--map", m, "--start", "-2,0,0", "--goal", "2,1,1.5", "--config", config,
        "--out", out2, "--seed", "4")
    assert json.loads(out2.read_text())["path"] == result["path"]


def test_bad_input_is_exit_two_or_a_status(small_weights, tmp_path):
    m = tmp_path / "flat.npz"
    run("terrain", "--type", "flat", "--seed", "1", "--out", m)
    r = run("plan", "--weights", small_weights, "--map", m, "--start", "-9,0,0", "--goal", "2,0,0")
    assert r.returncode == 2 and "off the map" in r.stderr
    r = run("plan", "--weights", small_weights, "--map", m, "--start", "nan,0,0", "--goal", "2,0,0")
    assert r.returncode == 2 and "--start" in r.stderr
    coarse = tmp_path / "coarse.npz"
    np.savez(coarse, elevation=np.zeros((160, 160), np.float32), resolution=0.05, origin=np.array([-4.0, -4.0]))
    r = run("plan", "--weights", small_weights, "--map", coarse, "--start", "-2,0,0", "--goal", "2,0,0")
    assert r.returncode == 2 and "resolution" in r.stderr
    small = tmp_path / "small.npz"
    np.savez(small, elevation=np.zeros((30, 30), np.float32), resolution=0.04, origin=np.array([0.0, 0.0]))
    r = run("plan", "--weights", small_weights, "--map", small, "--start", "0.5,0.5,0", "--goal", "0.6,0.6,0")
    assert r.returncode == 2 and "receptive field" in r.stderr
    unknown = tmp_path / "unknown.npz"
    np.savez(unknown, elevation=np.full((100, 100), np.nan, np.float32), resolution=0.04, origin=np.array([0.0, 0.0]))
    r = run("plan", "--weights", small_weights, "--map", unknown, "--start", "1,1,0", "--goal", "2,2,0")
    assert r.returncode == 2 and "unknown" in r.stderr
    out = tmp_path / "p.json"
    walls = tmp_path / "walls.npz"
    e = np.zeros((200, 200), np.float32)
    e[:, 95:105] = 1.5
    np.savez(walls, elevation=e, resolution=0.04, origin=np.array([-3.98, -3.98]))
    # Across the top of a 0.4 m wide, 1.5 m high wall: the feet hang in the air.
    r = run("plan", "--weights", small_weights, "--map", walls, "--start", "0,0,1.5708", "--goal", "2,2,0", "--out", out)
    assert r.returncode == 0 and json.loads(out.read_text())["status"] == "invalid_start"


def test_shipped_weights_plan_lower_risk_paths_than_the_shortest_path():
    """The paper's comparison: with the learned cost, the summed predicted risk along planned paths on
    rough and stepped terrain is lower than along the shortest valid path of the same graph."""
    shipped = os.path.join(ROOT, "weights", "motion_cost.safetensors")
    assert os.path.exists(shipped), "the shipped weights are part of the project"
    # 24 terrains: rough ground at the bench's d = 0.5 (0.13 m RMS) leaves a valid pair to about
    # a third of its queries.
    r = run("bench", "plan", "--weights", shipped, "--types", "rough,steps", "--terrains", 24, "--queries", 4,
            "--json")
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    risk = out["path_risk"]
    assert risk["all"]["pairs"] >= 40, risk
    # Successes are timed on their own; every query says what ended its sampling.
    assert out["success"]["queries"] == out["statuses"].get("success", 0) > 0
    assert out["success"]["max_s"] <= out["max_s"]
    assert sum(out["sampling_stops"].values()) == out["queries"] == 96
    assert set(out["sampling_stops"]) <= {"vertices", "edges", "samples", "time", "exhausted", "none"}
    for key in ("all", "rough", "steps"):
        assert risk[key]["learned_mean"] < risk[key]["shortest_mean"], (key, risk)


def test_bench_plan_refuses_unknown_terrain_types():
    r = run("bench", "plan", "--types", "rough,lava", "--json")
    assert r.returncode == 2 and "lava" in r.stderr
