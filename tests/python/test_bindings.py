"""The `stride` Python module against the `stride` program (the same library
calls, the same numbers and the same bad-input messages) and against PyTorch
(weights/reference.py, the independent reference)."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
EXE = os.environ.get("STRIDE_EXE", "")
ROBOT = os.path.join(ROOT, "configs", "robots", "anymal_c.yaml")
SHIPPED = os.path.join(ROOT, "weights", "motion_cost.safetensors")

if os.environ.get("STRIDE_PYTHON_MODULE_DIR"):
    sys.path.insert(0, os.environ["STRIDE_PYTHON_MODULE_DIR"])
    import stride  # noqa: E402  (built: a failed import is a failure)
else:
    stride = pytest.importorskip("stride")

needs_exe = pytest.mark.skipif(not (EXE and os.path.exists(EXE)), reason="STRIDE_EXE not built")


def cli(*args):
    return subprocess.run([EXE, *map(str, args)], capture_output=True, text=True, cwd=ROOT)


def cli_error(*args):
    """The message of a bad-input run of the program (exit 2)."""
    r = cli(*args)
    assert r.returncode == 2, (r.returncode, r.stdout, r.stderr)
    line = r.stderr.strip().splitlines()[-1]
    assert line.startswith("stride: error: "), line
    return line[len("stride: error: "):]


def module_error(call, *args, **kwargs):
    with pytest.raises(ValueError) as e:
        call(*args, **kwargs)
    assert isinstance(e.value, stride.InputError)
    return str(e.value)


def write_map(path, heights, resolution=0.04, origin=(-1.5, 2.25)):
    np.savez(path, elevation=np.asarray(heights, np.float32), resolution=np.float64(resolution),
             origin=np.asarray(origin, dtype=np.float64))


def random_edges(rng, n, rows, cols, origin=(-1.5, 2.25), resolution=0.04):
    starts = np.stack([rng.uniform(origin[0], origin[0] + resolution * rows, n),
                       rng.uniform(origin[1], origin[1] + resolution * cols, n)], 1)
    return np.concatenate([starts, rng.uniform(-3, 3, (n, 1)), starts + rng.uniform(-0.4, 0.4, (n, 2)),
                           rng.uniform(-3, 3, (n, 1))], 1).astype(np.float32)


@pytest.fixture(scope="module")
def flat_map(tmp_path_factory):
    path = tmp_path_factory.mktemp("m") / "flat.npz"
    assert cli("terrain", "--type", "flat", "--seed", "1", "--out", path).returncode == 0
    return path


def test_module_has_its_version_and_calls():
    assert stride.__version__.count(".") == 2
    for name in ("CostModel", "plan", "terrain", "rollout", "navigate", "InputError"):
        assert hasattr(stride, name)
    assert issubclass(stride.InputError, ValueError)


@needs_exe
def test_query_is_stride_infer_bit_for_bit_and_reference_py_within_1e4(tmp_path):
    rng = np.random.default_rng(4)
    rows, cols = 90, 110
    heights = (0.3 * np.sin(np.arange(rows)[:, None] / 7.0) * np.cos(np.arange(cols)[None, :] / 5.0)
               + 0.02 * rng.random((rows, cols))).astype(np.float32)
    write_map(tmp_path / "map.npz", heights)
    edges = random_edges(rng, 700, rows, cols)
    np.save(tmp_path / "edges.npy", edges)
    assert cli("infer", "--weights", SHIPPED, "--map", tmp_path / "map.npz", "--edges", tmp_path / "edges.npy",
               "--out", tmp_path / "costs.npy").returncode == 0
    model = stride.CostModel(SHIPPED)
    got = model.query(heights, 0.04, (-1.5, 2.25), edges)
    assert got.shape == (700, 3) and got.dtype == np.float32
    np.testing.assert_array_equal(got, np.load(tmp_path / "costs.npy"))
    # Other dtypes and layouts are converted, with the same result.
    np.testing.assert_array_equal(
        model.query(np.asfortranarray(heights.astype(np.float64)), 0.04, np.array([-1.5, 2.25]),
                    edges.astype(np.float64)), got)
    # Threads change nothing.
    np.testing.assert_array_equal(stride.CostModel(SHIPPED, threads=2).query(heights, 0.04, (-1.5, 2.25), edges), got)
    # normalized: time and energy over the file's maxima.
    info = model.info
    norm = model.query(heights, 0.04, (-1.5, 2.25), edges, normalized=True)
    np.testing.assert_allclose(norm[:, 0] * info["time_max"], got[:, 0], rtol=1e-5)
    np.testing.assert_allclose(norm[:, 2], got[:, 2])
    # PyTorch, the independent reference.
    subprocess.run([sys.executable, os.path.join(ROOT, "weights", "reference.py"), "--weights", SHIPPED,
                    "--map", str(tmp_path / "map.npz"), "--edges", str(tmp_path / "edges.npy"), "--out",
                    str(tmp_path / "ref.npy")], check=True)
    ref = np.load(tmp_path / "ref.npy")
    scale = np.maximum(np.abs(ref), np.sqrt((ref ** 2).mean(0)))
    assert (np.abs(got - ref) / scale).max() < 1e-4


def test_query_releases_the_gil():
    import threading
    import time
    model = stride.CostModel(SHIPPED)
    heights = np.zeros((600, 600), np.float32)
    edges = random_edges(np.random.default_rng(1), 20000, 600, 600)
    ticks = []
    stop = threading.Event()

    def tick():
        while not stop.is_set():
            ticks.append(time.perf_counter())
            time.sleep(0.002)

    t = threading.Thread(target=tick)
    t.start()
    begin = time.perf_counter()
    model.query(heights, 0.04, (-1.5, 2.25), edges)
    end = time.perf_counter()
    stop.set()
    t.join()
    during = [x for x in ticks if begin < x < end]
    # A query that held the GIL would let the other thread tick at most once or twice.
    assert end - begin < 0.05 or len(during) >= 5, (end - begin, len(during))


@needs_exe
@pytest.mark.parametrize("kind,difficulty,seed", [("stairs", 0.5, 1), (None, None, 5), ("gaps", None, 2)])
def test_terrain_is_stride_terrain(tmp_path, kind, difficulty, seed):
    args = ["terrain", "--seed", seed, "--out", tmp_path / "t.npz", "--json"]
    if kind:
        args += ["--type", kind]
    if difficulty is not None:
        args += ["--difficulty", difficulty]
    r = cli(*args)
    assert r.returncode == 0, r.stderr
    summary = json.loads(r.stdout)
    m = stride.terrain(kind, difficulty, seed)
    ref = np.load(tmp_path / "t.npz")
    assert m["type"] == summary["type"] and m["difficulty"] == summary["difficulty"]
    for key in ("elevation", "steppable", "origin"):
        np.testing.assert_array_equal(m[key], ref[key])
    assert m["resolution"] == float(ref["resolution"])
    # The arrays are views of the generated map, not copies.
    assert m["elevation"].dtype == np.float32 and not m["elevation"].flags.owndata
    assert m["elevation"].flags.c_contiguous


def timing_free(result):
    out = json.loads(json.dumps(result))
    for key in list(out.get("stats", {})):
        if key.endswith("_s"):
            del out["stats"][key]
    if "sim" in out:
        out["sim"].pop("wall_s")
        out["sim"].pop("real_time_factor")
    return out


@needs_exe
def test_plan_is_stride_plan_from_a_file_or_arrays(tmp_path, small_weights, flat_map):
    config = tmp_path / "planner.yaml"
    config.write_text("planner:\n  cost:\n    risk_threshold: 1.0\n  sampling:\n    max_vertices: 800\n")
    r = cli("plan", "--weights", small_weights, "--map", flat_map, "--start", "-2,0,0", "--goal", "2,1,1.5",
            "--config", config, "--seed", "4", "--robot", ROBOT, "--out", tmp_path / "path.json")
    assert r.returncode == 0, r.stderr
    want = timing_free(json.loads((tmp_path / "path.json").read_text()))
    got = stride.plan(str(small_weights), str(flat_map), (-2, 0, 0), (2, 1, 1.5), robot=ROBOT, config=str(config),
                      seed=4)
    assert isinstance(got, dict) and got["status"] == "success"
    assert timing_free(got) == want
    arrays = dict(np.load(flat_map))
    got = stride.plan(str(small_weights), arrays, [-2, 0, 0], np.array([2, 1, 1.5]), robot=ROBOT, config=str(config),
                      seed=4)
    assert timing_free(got) == want
    # A generated map goes straight in.
    m = stride.terrain("flat", 0.0, 1)
    assert timing_free(stride.plan(str(small_weights), m, (-2, 0, 0), (2, 1, 1.5), robot=ROBOT, config=str(config),
                                   seed=4)) == want


@needs_exe
def test_plan_precision_is_stride_plan_precision(tmp_path, flat_map):
    # bf16 dot products where the CPU has them (AVX512-BF16), fp32 otherwise:
    # the program and the module make the same choice and the same path.
    config = tmp_path / "planner.yaml"
    config.write_text("planner:\n  sampling:\n    max_vertices: 600\n")
    r = cli("plan", "--weights", SHIPPED, "--map", flat_map, "--start", "-2,0,0", "--goal", "2,1,1.5",
            "--config", config, "--seed", "4", "--robot", ROBOT, "--precision", "bf16", "--out", tmp_path / "path.json")
    assert r.returncode == 0, r.stderr
    want = timing_free(json.loads((tmp_path / "path.json").read_text()))
    got = stride.plan(SHIPPED, str(flat_map), (-2, 0, 0), (2, 1, 1.5), robot=ROBOT, config=str(config), seed=4,
                      precision="bf16")
    assert got["status"] == "success"
    assert timing_free(got) == want
    info = stride.CostModel(SHIPPED, precision="bf16").info
    assert info["precision"] in ("fp32", "bf16") and info["precision_note"]
    assert stride.CostModel(SHIPPED).info["precision"] == "fp32"
    with pytest.raises(ValueError, match="precision"):
        stride.plan(SHIPPED, str(flat_map), (-2, 0, 0), (2, 1, 1.5), robot=ROBOT, precision="fp16")
    r = cli("plan", "--weights", SHIPPED, "--map", flat_map, "--start", "-2,0,0", "--goal", "2,1,1.5",
            "--robot", ROBOT, "--precision", "fp16")
    assert r.returncode == 2 and "precision" in r.stderr


@needs_exe
def test_plan_exploration_path_is_stride_plan(tmp_path, small_weights, flat_map):
    poses = [[0.5, 0, 0], [1.5, 0.5, 0], [3, 2.5, 0]]
    (tmp_path / "poses.json").write_text(json.dumps(poses))
    config = tmp_path / "planner.yaml"
    config.write_text("planner:\n  sampling:\n    max_vertices: 800\n")
    r = cli("plan", "--weights", small_weights, "--map", flat_map, "--start", "-1,0,0", "--exploration-path",
            tmp_path / "poses.json", "--seed", "2", "--robot", ROBOT, "--config", config, "--out", tmp_path / "path.json")
    assert r.returncode == 0, r.stderr
    want = timing_free(json.loads((tmp_path / "path.json").read_text()))
    got = stride.plan(str(small_weights), str(flat_map), (-1, 0, 0), robot=ROBOT, seed=2, config=str(config),
                      exploration_path=poses)
    assert timing_free(got) == want and "reached" in got


@needs_exe
def test_rollout_is_stride_rollout_json(flat_map):
    r = cli("rollout", "--robot", ROBOT, "--map", flat_map, "--start", "0,0,0", "--goal", "0.4,0,0", "--trials", "2",
            "--seed", "3", "--json")
    assert r.returncode == 0, r.stderr
    want = timing_free(json.loads(r.stdout))
    got = stride.rollout(ROBOT, str(flat_map), (0, 0, 0), (0.4, 0, 0), trials=2, seed=3)
    assert set(got) >= {"labels", "trials"} and len(got["trials"]) == 2
    assert timing_free(got) == want


# ---- bad input: ValueError with the program's exit-2 message ---------------------------


@needs_exe
def test_bad_weights_file(tmp_path, flat_map):
    (tmp_path / "bad.safetensors").write_bytes(b"hello world")
    np.save(tmp_path / "edges.npy", np.zeros((2, 6), np.float32))
    want = cli_error("infer", "--weights", tmp_path / "bad.safetensors", "--map", flat_map, "--edges",
                     tmp_path / "edges.npy", "--out", tmp_path / "c.npy")
    assert module_error(stride.CostModel, str(tmp_path / "bad.safetensors")) == want
    want = cli_error("infer", "--weights", tmp_path / "none.safetensors", "--map", flat_map, "--edges",
                     tmp_path / "edges.npy", "--out", tmp_path / "c.npy")
    assert module_error(stride.CostModel, str(tmp_path / "none.safetensors")) == want


@needs_exe
@pytest.mark.parametrize("case", ["unknown_cell", "resolution", "too_small"])
def test_bad_map_for_query(tmp_path, case):
    heights, resolution = np.zeros((80, 80), np.float32), 0.04
    if case == "unknown_cell":
        heights[10, 12] = np.nan
    elif case == "resolution":
        resolution = 0.05
    else:
        heights = np.zeros((12, 12), np.float32)
    write_map(tmp_path / "map.npz", heights, resolution)
    np.save(tmp_path / "edges.npy", np.zeros((2, 6), np.float32))
    want = cli_error("infer", "--weights", SHIPPED, "--map", tmp_path / "map.npz", "--edges", tmp_path / "edges.npy",
                     "--out", tmp_path / "c.npy")
    got = module_error(stride.CostModel(SHIPPED).query, heights, resolution, (-1.5, 2.25), np.zeros((2, 6)))
    assert got == want


@needs_exe
@pytest.mark.parametrize("edges", [np.zeros((2, 5), np.float32), np.zeros(6, np.float32),
                                   np.array([[0, 0, np.nan, 0.1, 0, 0]], np.float32)])
def test_bad_edges(tmp_path, edges):
    heights = np.zeros((80, 80), np.float32)
    write_map(tmp_path / "map.npz", heights)
    np.save(tmp_path / "edges.npy", edges)
    want = cli_error("infer", "--weights", SHIPPED, "--map", tmp_path / "map.npz", "--edges", tmp_path / "edges.npy",
                     "--out", tmp_path / "c.npy")
    got = module_error(stride.CostModel(SHIPPED).query, heights, 0.04, (-1.5, 2.25), edges)
    # The program names the edges file where the module names its argument.
    assert want.startswith(str(tmp_path / "edges.npy") + ": ") and got.startswith("edges: ")
    assert got[len("edges: "):] == want[len(str(tmp_path / "edges.npy") + ": "):]


@needs_exe
@pytest.mark.parametrize("args,kwargs", [(["--type", "lava"], dict(type="lava")),
                                         (["--type", "steps", "--difficulty", "2"], dict(type="steps", difficulty=2.0)),
                                         (["--difficulty", "-0.5"], dict(difficulty=-0.5))])
def test_bad_terrain_query(tmp_path, args, kwargs):
    want = cli_error("terrain", *args, "--seed", "1", "--out", tmp_path / "t.npz")
    assert module_error(stride.terrain, seed=1, **kwargs) == want


@needs_exe
def test_bad_terrain_config(tmp_path):
    (tmp_path / "terrain.yaml").write_text("terrain:\n  resolutoin: 0.04\n")
    want = cli_error("terrain", "--config", tmp_path / "terrain.yaml", "--out", tmp_path / "t.npz")
    assert module_error(stride.terrain, config=str(tmp_path / "terrain.yaml")) == want


@needs_exe
@pytest.mark.parametrize("case", ["off_map", "too_fine", "robot", "config", "weights"])
def test_bad_plan_query(tmp_path, small_weights, flat_map, case):
    m, start, robot, config, weights = flat_map, "-2,0,0", ROBOT, None, small_weights
    if case == "off_map":
        start = "-9,0,0"
    elif case == "too_fine":  # another resolution is resampled, but not one under the planner's 5 mm
        m = tmp_path / "fine.npz"
        write_map(m, np.zeros((160, 160)), 1e-4, (-4, -4))
    elif case == "robot":
        robot = str(tmp_path / "no_robot.yaml")
    elif case == "config":
        config = tmp_path / "planner.yaml"
        config.write_text("planner:\n  sampling:\n    max_vertices: -3\n")
    else:
        weights = tmp_path / "none.safetensors"
    args = ["plan", "--weights", weights, "--map", m, "--start", start, "--goal", "2,0,0", "--robot", robot]
    if config:
        args += ["--config", config]
    want = cli_error(*args)
    got = module_error(stride.plan, str(weights), str(m), [float(v) for v in start.split(",")], (2, 0, 0),
                       robot=robot, config=str(config) if config else None)
    assert got == want


@needs_exe
@pytest.mark.parametrize("field,value", [("resolution", -1.0), ("origin", [0.0, np.inf]),
                                         ("elevation", np.zeros(5, np.float32))])
def test_bad_map_arrays_name_the_field_as_a_map_file_would(tmp_path, small_weights, field, value):
    arrays = dict(elevation=np.zeros((100, 100), np.float32), resolution=np.float64(0.04),
                  origin=np.array([0.0, 0.0]))
    arrays[field] = value
    np.savez(tmp_path / "bad.npz", **arrays)
    want = cli_error("plan", "--weights", small_weights, "--map", tmp_path / "bad.npz", "--start", "1,1,0", "--goal",
                     "2,2,0")
    got = module_error(stride.plan, str(small_weights), arrays, (1, 1, 0), (2, 2, 0), robot=ROBOT)
    assert want.startswith(str(tmp_path / "bad.npz") + ": ") and got.startswith("map: ")
    assert got[len("map: "):] == want[len(str(tmp_path / "bad.npz") + ": "):]
    # The file itself gives the program's message word for word.
    assert module_error(stride.plan, str(small_weights), str(tmp_path / "bad.npz"), (1, 1, 0), (2, 2, 0),
                        robot=ROBOT) == want


@needs_exe
@pytest.mark.parametrize("case", ["off_map", "robot", "config"])
def test_bad_rollout_query(tmp_path, flat_map, case):
    start, robot, config = "0,0,0", ROBOT, None
    if case == "off_map":
        start = "7,0,0"
    elif case == "robot":
        robot = str(tmp_path / "no_robot.yaml")
    else:
        config = tmp_path / "rollout.yaml"
        config.write_text("rollout:\n  no_such_key: 1\n")
    args = ["rollout", "--robot", robot, "--map", flat_map, "--start", start, "--goal", "0.4,0,0", "--trials", "1"]
    if config:
        args += ["--config", config]
    want = cli_error(*args)
    got = module_error(stride.rollout, robot, str(flat_map), [float(v) for v in start.split(",")], (0.4, 0, 0),
                       trials=1, config=str(config) if config else None)
    assert got == want


def test_bad_python_arguments_are_value_errors():
    model = stride.CostModel(SHIPPED)
    with pytest.raises(ValueError, match="elevation"):
        model.query(np.zeros((2, 3, 4), np.float32), 0.04, (0, 0), np.zeros((1, 6)))
    with pytest.raises(ValueError, match="origin"):
        model.query(np.zeros((80, 80), np.float32), 0.04, (0, 0, 0), np.zeros((1, 6)))
    with pytest.raises(ValueError, match="start"):
        stride.plan(SHIPPED, stride.terrain("flat", 0.0, 1), (0, 0), (1, 1, 0), robot=ROBOT)
    with pytest.raises(ValueError, match="map"):
        stride.plan(SHIPPED, 42, (0, 0, 0), (1, 1, 0), robot=ROBOT)
    with pytest.raises(ValueError, match="seed"):
        stride.rollout(ROBOT, {"elevation": np.zeros((80, 80))}, (0, 0, 0), (1, 0, 0), seed=-1)


@needs_exe
def test_navigate_is_stride_navigate(tmp_path, flat_map):
    config = tmp_path / "planner.yaml"
    config.write_text("planner:\n  sampling:\n    max_vertices: 1200\n    max_time: 600\n  time_budget:\n    base: 600\n")
    args = ["--weights", SHIPPED, "--map", flat_map, "--start", "-1,0,0", "--goal", "0.5,0,0", "--runs", "2",
            "--seed", "3", "--config", config, "--robot", ROBOT, "--planner", "no_pruning", "--lookahead", "0.3"]
    r = cli("navigate", *args, "--json")
    assert r.returncode == 0, r.stderr
    want = json.loads(r.stdout.strip().splitlines()[-1])
    got = stride.navigate(SHIPPED, str(flat_map), (-1, 0, 0), (0.5, 0, 0), robot=ROBOT, planner="no_pruning", runs=2,
                          seed=3, config=str(config), lookahead=0.3)
    assert got == want
    assert got["summary"]["runs"] == 2
    assert all(run["outcome"] in ("reached", "fell", "stuck", "timeout") for run in got["runs"])
    # Bad input raises InputError with the program's message.
    assert "runs" in module_error(stride.navigate, SHIPPED, str(flat_map), (-1, 0, 0), (0.5, 0, 0), robot=ROBOT, runs=0)
    assert "lookahead" in module_error(stride.navigate, SHIPPED, str(flat_map), (-1, 0, 0), (0.5, 0, 0), robot=ROBOT,
                                       lookahead=0)
    assert "unknown planner" in module_error(stride.navigate, SHIPPED, str(flat_map), (-1, 0, 0), (0.5, 0, 0),
                                             robot=ROBOT, planner="dijkstra")
