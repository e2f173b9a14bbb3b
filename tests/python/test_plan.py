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
                "total_s", "budget_s", "sampling_area", "vertex_target"):
        assert key in stats
    yaws = [p["yaw"] for p in result["path"]]
    turn = sum(abs((b - a + np.pi) % (2 * np.pi) - np.pi) for a, b in zip(yaws, yaws[1:]))
    assert result["heading_change"] == pytest.approx(turn, abs=1e-6)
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
    # Another resolution than the network's is resampled to it, not refused.
    coarse_out, no_pruning = tmp_path / "coarse.json", tmp_path / "no_pruning.yaml"
    no_pruning.write_text("planner:\n  cost:\n    risk_threshold: 1.0\n")
    r = run("plan", "--weights", small_weights, "--map", coarse, "--start", "-2,0,0", "--goal", "2,0,0",
            "--config", no_pruning, "--out", coarse_out)
    assert r.returncode == 0, r.stderr
    assert json.loads(coarse_out.read_text())["status"] == "success"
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
    # Each status group is timed on its own, and every failure says why.
    groups = ("success", "no_path", "invalid")
    assert sum(out[g]["queries"] for g in groups) == 96
    failures = sum(n for status, n in out["statuses"].items() if status != "success")
    assert sum(out["reasons"].values()) == failures
    for key in ("all", "rough", "steps"):
        assert risk[key]["learned_mean"] < risk[key]["shortest_mean"], (key, risk)


def test_bench_plan_refuses_unknown_terrain_types():
    r = run("bench", "plan", "--types", "rough,lava", "--json")
    assert r.returncode == 2 and "lava" in r.stderr


def check_bench_json(out, queries):
    """The fields every `bench plan --json` has, consistent with one another."""
    groups = ("success", "no_path", "invalid")
    assert out["queries"] == len(out["per_query"]) == queries
    assert sum(out[g]["queries"] for g in groups) == queries
    for g in groups:
        assert set(out[g]) == {"queries", "median_s", "p95_s", "max_s"}
        assert out[g]["median_s"] <= out[g]["max_s"]
    statuses = {}
    for q in out["per_query"]:
        statuses[q["status"]] = statuses.get(q["status"], 0) + 1
        assert q["distance"] == pytest.approx(np.hypot(q["goal"][0] - q["start"][0], q["goal"][1] - q["start"][1]))
        # No connection between poses < 15 m apart; suspect of too few
        # vertices when sampling also fell short of its target.
        near = (q["status"] == "no_path" and q["distance"] < 15 and
                q["reason"] in ("isolated start", "isolated goal", "disconnected"))
        assert q["near_no_connection"] == near
        assert q["suspect"] == (near and q["sampling_stop"] not in ("vertices", "edges"))
    assert statuses == out["statuses"]
    reasons = {}
    for q in out["per_query"]:
        if q["status"] != "success":
            key = q["status"] + ": " + q["reason"]
            reasons[key] = reasons.get(key, 0) + 1
    assert reasons == out["reasons"]
    assert out["suspect_no_path"] == sum(q["suspect"] for q in out["per_query"])
    assert out["near_no_connection"] == sum(q["near_no_connection"] for q in out["per_query"])
    assert sum(out["sampling_stops"].values()) == queries
    assert sum(sum(u["statuses"].values()) for u in out["unknown"]) == queries
    assert 1 < out["peak_rss_mib"] < 100000
    assert out["cpu"]


def test_bench_plan_times_statuses_apart_on_maps_with_unknown_cells(small_weights, tmp_path):
    config = tmp_path / "planner.yaml"
    config.write_text("planner:\n  sampling:\n    max_vertices: 300\n    max_time: 0.5\n")
    r = run("bench", "plan", "--weights", small_weights, "--types", "flat", "--terrains", 3, "--queries", 2,
            "--size", 6, "--unknown", "0,0.3", "--unknown-pattern", "both", "--config", config, "--no-shortest",
            "--json")
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    check_bench_json(out, 6)
    assert out["map"]["size"] == [6.0, 6.0] and out["map"]["rows"] == out["map"]["cols"] == 150
    # One flat terrain, three ways: as generated, 30 % scattered unknown, 30 % in blocks.
    assert [(u["fraction"], u["pattern"], u["maps"]) for u in out["unknown"]] == [
        (0, "none", 1), (0.3, "scattered", 1), (0.3, "blocks", 1)]
    assert out["unknown"][0]["actual_fraction"] == 0
    assert out["unknown"][1]["actual_fraction"] == pytest.approx(0.3, abs=1e-4)
    assert out["unknown"][2]["actual_fraction"] == pytest.approx(0.3, abs=1e-4)
    for u in out["unknown"]:
        assert u["success"]["queries"] == u["statuses"].get("success", 0)
    assert out["path_risk"] == {}
    # The same seed draws the same unknown cells and queries.
    again = json.loads(run("bench", "plan", "--weights", small_weights, "--types", "flat", "--terrains", 3,
                           "--queries", 2, "--size", 6, "--unknown", "0,0.3", "--unknown-pattern", "both",
                           "--config", config, "--no-shortest", "--json").stdout)
    assert [q["start"] for q in again["per_query"]] == [q["start"] for q in out["per_query"]]


def test_bench_plan_on_a_given_map_draws_queries_on_known_steppable_cells(small_weights, tmp_path):
    e = np.zeros((150, 150), np.float32)
    e[:, :60] = np.nan          # x from -2.98, y below -0.58: unknown
    e[90:110, 90:110] = 1.0     # a 0.8 m box, its rim not steppable
    m = tmp_path / "given.npz"
    np.savez(m, elevation=e, resolution=0.04, origin=np.array([-2.98, -2.98]))
    config = tmp_path / "planner.yaml"
    config.write_text("planner:\n  sampling:\n    max_vertices: 300\n    max_time: 0.5\n")
    r = run("bench", "plan", "--weights", small_weights, "--map", m, "--queries", 5, "--config", config,
            "--no-shortest", "--json")
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    check_bench_json(out, 5)
    assert out["map"]["source"] == str(m) and out["map"]["maps"] == 1
    for q in out["per_query"]:
        for x, y, _ in (q["start"], q["goal"]):
            i, j = int(round((x + 2.98) / 0.04)), int(round((y + 2.98) / 0.04))
            assert not np.isnan(e[i, j]) and -2.0 <= x <= 2.0 and -2.0 <= y <= 2.0
    # With --unknown the given map is benched once per setting.
    r = run("bench", "plan", "--weights", small_weights, "--map", m, "--queries", 1, "--config", config,
            "--unknown", "0,0.2", "--no-shortest", "--json")
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    check_bench_json(out, 2)
    assert out["unknown"][1]["actual_fraction"] == pytest.approx(0.4)  # 40 % unknown already: 0.2 adds none


def test_bench_plan_refuses_bad_unknown_size_and_map_options(small_weights, tmp_path):
    for args, message in ((("--unknown", "0,1.5"), "--unknown"), (("--unknown", "0,"), "--unknown"),
                          (("--unknown-pattern", "dots"), "--unknown-pattern"), (("--size", "1"), "--size"),
                          (("--map", tmp_path / "missing.npz"), "missing.npz"),
                          (("--map", tmp_path / "missing.npz", "--size", "20"), "--map"),
                          (("--known-radius", "-1"), "--known-radius")):
        r = run("bench", "plan", "--weights", small_weights, *args, "--json")
        assert r.returncode == 2 and message in r.stderr, (args, r.stderr)


def test_plan_replan_walks_and_replans_warm_on_a_scrolling_window(small_weights, tmp_path):
    m = tmp_path / "long.npz"
    e = np.zeros((300, 200), np.float32)
    e[150:156, :80] = 1.0  # a wall across part of the way
    np.savez(m, elevation=e, resolution=0.04, origin=np.array([-6.0, -4.0]))
    config = tmp_path / "planner.yaml"
    config.write_text("planner:\n  cost:\n    risk_threshold: 1.0\n  sampling:\n    max_vertices: 800\n")
    out, png = tmp_path / "replan.json", tmp_path / "replan.png"
    r = run("plan", "--weights", small_weights, "--map", m, "--start", "-4,0,0", "--goal", "5,0,0", "--config", config,
            "--replan", 4, "--window", 6, "--step", 0.4, "--out", out, "--png", png)
    assert r.returncode == 0, r.stderr
    assert r.stdout.count("update ") == 4 and "warm" in r.stdout
    result = json.loads(out.read_text())
    updates = result["updates"]
    assert len(updates) == 4 and all(u["status"] == "success" for u in updates)
    assert [u["warm"] for u in updates] == [False, True, True, True]
    assert all(u["carried"] > 0 for u in updates[1:])
    # The robot walked: each start is further along x.
    xs = [u["start"][0] for u in updates]
    assert all(b > a for a, b in zip(xs, xs[1:]))
    assert result["status"] == "success" and png.read_bytes()[:4] == b"\x89PNG"
    r = run("plan", "--weights", small_weights, "--map", m, "--start", "-4,0,0", "--goal", "5,0,0", "--replan", 2,
            "--window", -1)
    assert r.returncode == 2 and "--window" in r.stderr


def test_bench_replan_compares_warm_and_cold_updates_in_one_run(small_weights, tmp_path):
    config = tmp_path / "planner.yaml"  # random weights: no pruning, so that every update finds a path
    config.write_text("planner:\n  cost:\n    risk_threshold: 1.0\n")
    r = run("bench", "replan", "--weights", small_weights, "--terrains", 1, "--updates", 3, "--types", "rough",
            "--config", config, "--json")
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["updates"] == 2 and out["warm_updates"] == 2
    assert out["warm_median_s"] > 0 and out["cold_median_s"] > 0
    assert out["ratio_of_medians"] == pytest.approx(out["warm_median_s"] / out["cold_median_s"])
    assert {"processing_s", "sampling_s", "cost_query_s", "search_s", "refine_s"} <= set(out["warm_stages_median_s"])
