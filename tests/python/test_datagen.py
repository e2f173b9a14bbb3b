"""The dataset job end to end: formats, determinism, SIGKILL and resume, shards, bad input."""
import filecmp
import json
import os
import random
import shutil
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
sys.path.insert(0, os.path.join(ROOT, "weights"))
import stride_dataset  # noqa: E402

STRIDE = os.environ.get("STRIDE_EXE", "stride")
K = 3


def write_config(tmp_path, samples=12, chunk=3, trials=K, extra=""):
    path = tmp_path / "datagen.yaml"
    path.write_text(f"""datagen:
  seed: 5
  samples: {samples}
  chunk_size: {chunk}
  trials: {trials}
  robot: {ROOT}/configs/robots/anymal_c.yaml
  rollout: {ROOT}/configs/rollout.yaml
  terrain:
    config: {ROOT}/configs/terrain.yaml
    samples_per_terrain: 4
    mix: {{flat: 1, rough: 1, steps: 1}}
{extra}""")
    return path


def datagen(config, out, *args, check=True):
    r = subprocess.run([STRIDE, "datagen", "--config", str(config), "--out", str(out), "--quiet", *map(str, args)],
                       capture_output=True, text=True)
    if check:
        assert r.returncode == 0, r.stderr
    return r


def chunk_files(d):
    return sorted(f for f in os.listdir(os.path.join(d, "chunks")) if f.endswith(".npz"))


def assert_same_chunks(a, b):
    assert chunk_files(a) == chunk_files(b)
    for f in chunk_files(a):
        assert filecmp.cmp(os.path.join(a, "chunks", f), os.path.join(b, "chunks", f), shallow=False), f


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("ref")
    config = write_config(tmp)
    out = tmp / "ref"
    datagen(config, out, "--threads", 1)
    return config, out


def test_chunks_hold_the_designed_arrays(reference):
    _, out = reference
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["complete"] and manifest["samples_completed"] == 12
    assert manifest["patch"] == {"size": 50, "feature_stride": 2, "resolution": 0.04}
    assert manifest["physics_version"] == 8
    assert manifest["arrays"] == list(stride_dataset.ARRAYS + stride_dataset.OPTIONAL_ARRAYS)
    assert len(manifest["chunks"]) == 4
    redraws = []
    for c in manifest["chunks"]:
        with np.load(out / c["file"]) as a:
            n = c["count"]
            assert a["patch"].dtype == np.float32 and a["patch"].shape == (n, 50, 50)
            assert a["start"].dtype == np.float32 and a["start"].shape == (n, 3)
            assert a["goal"].dtype == np.float32 and a["goal"].shape == (n, 3)
            for name in ("time", "energy", "risk"):
                assert a[name].dtype == np.float32 and a[name].shape == (n,)
            assert a["n_success"].dtype == np.uint8 and a["outcome"].dtype == np.uint8
            assert a["outcome"].shape == (n, K) and set(np.unique(a["outcome"])) <= {0, 1, 2, 3}
            assert a["terrain_id"].dtype == np.uint32 and a["index"].dtype == np.uint64
            assert list(a["index"]) == list(range(c["first"], c["first"] + n))
            assert a["spawn_redraws"].dtype == np.uint8 and a["spawn_redraws"].shape == (n,)
            redraws.append(a["spawn_redraws"])
            # risk is a multiple of 1/K in [0, 1], and agrees with the outcomes
            assert np.allclose(a["risk"] * K, np.round(a["risk"] * K), atol=1e-5)
            assert np.all((a["risk"] >= 0) & (a["risk"] <= 1))
            assert np.array_equal(a["n_success"], (a["outcome"] == 0).sum(axis=1))
            assert np.allclose(a["risk"], 1 - a["n_success"] / K)
            # time and energy are NaN exactly where no trial succeeded
            none = a["n_success"] == 0
            assert np.array_equal(np.isnan(a["time"]), none) and np.array_equal(np.isnan(a["energy"]), none)
            # the patch is relative to the start height: the centre is near 0
            centre = a["patch"][:, 24:26, 24:26]
            assert np.all(np.abs(centre) < 0.5)
            # goals within the configured 0.6 m
            assert np.all(np.hypot(*(a["goal"][:, :2] - a["start"][:, :2]).T) <= 0.6 + 1e-5)
    redraws = np.concatenate(redraws)
    assert manifest["label_stats"]["spawn_redraws"] == int(redraws.sum())
    assert manifest["label_stats"]["samples_redrawn"] == int((redraws > 0).sum())
    assert manifest["config"]["datagen"]["sampling"]["spawn_redraws"] == 20


def test_python_loader_reads_and_verifies(reference, tmp_path):
    _, out = reference
    data = stride_dataset.load_dataset(str(out))
    assert data["patch"].shape == (12, 50, 50) and list(data["index"]) == list(range(12))
    assert data["spawn_redraws"].dtype == np.uint8 and data["spawn_redraws"].shape == (12,)
    copy = tmp_path / "copy"
    shutil.copytree(out, copy)
    with open(copy / "chunks" / "chunk-0000001.npz", "r+b") as f:
        f.seek(100)
        f.write(b"\x00\x01\x02")
    with pytest.raises(stride_dataset.DatasetError, match="sha256"):
        stride_dataset.load_dataset(str(copy))
    torch = pytest.importorskip("torch")
    ds = stride_dataset.StrideDataset(str(out))
    patch, start, goal, labels, mask = ds[0]
    assert patch.shape == (1, 50, 50) and labels.shape == (3,) and mask.shape == (2,)
    assert float(labels[:2].max()) <= 1.0 + 1e-6
    assert isinstance(patch, torch.Tensor)


def test_two_threads_and_three_shards_give_the_same_bytes(reference, tmp_path):
    config, ref = reference
    two = tmp_path / "two"
    datagen(config, two, "--threads", 2)
    assert_same_chunks(ref, two)
    assert filecmp.cmp(ref / "manifest.json", two / "manifest.json", shallow=False)
    sharded = tmp_path / "sharded"
    procs = [subprocess.Popen([STRIDE, "datagen", "--config", str(config), "--out", str(sharded), "--quiet",
                               "--threads", "1", "--shard", str(i), "--num-shards", "3"],
                              stdout=subprocess.DEVNULL, stderr=subprocess.PIPE) for i in range(3)]
    for p in procs:
        assert p.wait() == 0, p.stderr.read()
    assert_same_chunks(ref, sharded)
    assert filecmp.cmp(ref / "manifest.json", sharded / "manifest.json", shallow=False)
    info = json.loads(subprocess.run([STRIDE, "dataset", "info", str(sharded), "--json", "--num-shards", "3"],
                                     capture_output=True, text=True, check=True).stdout)
    assert info["complete"] and info["verified"]
    assert [s["chunks_done"] for s in info["shards"]] == [2, 1, 1]


def test_sigkill_at_random_moments_then_resume_is_byte_identical(reference, tmp_path):
    config, ref = reference
    out = tmp_path / "killed"
    rng = random.Random(1234)
    for _ in range(5):
        p = subprocess.Popen([STRIDE, "datagen", "--config", str(config), "--out", str(out), "--quiet",
                              "--threads", "2"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        time.sleep(rng.uniform(0.05, 1.5))
        p.send_signal(signal.SIGKILL)
        p.wait()
        # No half chunk under a real name: every chunk present has a matching record.
        for f in chunk_files(out) if (out / "chunks").exists() else []:
            record = out / "chunks" / f.replace(".npz", ".json")
            if record.exists():
                assert json.loads(record.read_text())["sha256"] == stride_dataset._sha256(out / "chunks" / f)
    r = datagen(config, out, "--threads", 2)
    assert_same_chunks(ref, out)
    assert filecmp.cmp(ref / "manifest.json", out / "manifest.json", shallow=False)


def test_restart_reuses_verified_chunks_and_redoes_corrupt_ones(reference, tmp_path):
    config, ref = reference
    out = tmp_path / "resume"
    shutil.copytree(ref, out)
    with open(out / "chunks" / "chunk-0000002.npz", "r+b") as f:
        f.seek(200)
        f.write(b"garbage")
    r = subprocess.run([STRIDE, "datagen", "--config", str(config), "--out", str(out), "--json"],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    summary = json.loads(r.stdout)
    assert summary["chunks_reused"] == 3 and summary["chunks_generated"] == 1
    assert_same_chunks(ref, out)


def test_growing_the_planned_size_keeps_the_chunks_and_matches_a_full_run(reference, tmp_path):
    config, ref = reference
    out = tmp_path / "grown"
    # 7 samples: chunks 0 and 1 full, chunk 2 partial (1 of 3).
    datagen(config, out, "--samples", 7, "--threads", 2)
    partial = json.loads((out / "manifest.json").read_text())
    assert partial["complete"] and partial["samples_completed"] == 7
    r = subprocess.run([STRIDE, "datagen", "--config", str(config), "--out", str(out), "--json"],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert "planned size changed from 7 to 12" in r.stderr
    summary = json.loads(r.stdout)
    assert summary["chunks_reused"] == 2 and summary["chunks_generated"] == 2
    assert_same_chunks(ref, out)
    assert filecmp.cmp(ref / "manifest.json", out / "manifest.json", shallow=False)


def test_changed_config_on_resume_is_refused_naming_the_keys(reference, tmp_path):
    config, ref = reference
    out = tmp_path / "changed"
    shutil.copytree(ref, out)
    other = write_config(tmp_path, trials=4)
    r = datagen(other, out, check=False)
    assert r.returncode == 2
    assert "datagen.trials: 3 -> 4" in r.stderr
    r = datagen(config, out, "--seed", 6, check=False)
    assert r.returncode == 2 and "datagen.seed" in r.stderr


def test_bad_input_is_exit_two(tmp_path):
    bad = write_config(tmp_path, extra="  sampling:\n    goal_radus: 0.5\n")
    r = datagen(bad, tmp_path / "x", check=False)
    assert r.returncode == 2 and "datagen.sampling.goal_radus" in r.stderr
    config = write_config(tmp_path)
    r = datagen(config, tmp_path / "y", "--shard", 3, "--num-shards", 3, check=False)
    assert r.returncode == 2 and "--shard" in r.stderr
    blocker = tmp_path / "a_file"
    blocker.write_text("not a directory")
    r = datagen(config, blocker / "out", check=False)
    assert r.returncode == 2 and "cannot create" in r.stderr
    r = subprocess.run([STRIDE, "dataset", "info", str(tmp_path)], capture_output=True, text=True)
    assert r.returncode == 2 and "manifest.json" in r.stderr


def test_disk_full_mid_chunk_leaves_no_corrupt_chunk(tmp_path):
    if os.geteuid() != 0:
        pytest.skip("needs root to mount a small tmpfs")
    mnt = tmp_path / "small"
    mnt.mkdir()
    if subprocess.run(["mount", "-t", "tmpfs", "-o", "size=96k", "tmpfs", str(mnt)]).returncode != 0:
        pytest.skip("cannot mount a tmpfs here")
    try:
        config = write_config(tmp_path, samples=24, chunk=3)
        r = datagen(config, mnt / "ds", "--threads", 1, check=False)
        assert r.returncode == 2, r.stderr
        assert "disk full" in r.stderr or "cannot write" in r.stderr
        for f in chunk_files(mnt / "ds"):
            record = mnt / "ds" / "chunks" / f.replace(".npz", ".json")
            assert record.exists(), f"{f} has no record"
            assert json.loads(record.read_text())["sha256"] == stride_dataset._sha256(mnt / "ds" / "chunks" / f)
    finally:
        subprocess.run(["umount", str(mnt)])


def test_dataset_info_reports_and_draws(reference, tmp_path):
    _, out = reference
    png = tmp_path / "stats.png"
    r = subprocess.run([STRIDE, "dataset", "info", str(out), "--json", "--png", str(png)],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    info = json.loads(r.stdout)
    assert info["samples_complete"] == 12 and info["verified"]
    assert info["physics_version"] == 8
    redraws = stride_dataset.load_dataset(str(out))["spawn_redraws"]
    assert info["invalid_spawns"] == {"redraws": int(redraws.sum()), "samples": int((redraws > 0).sum()),
                                      "saturated": False, "unsettled": 0}
    assert set(info["per_type"]) <= {"flat", "rough", "steps"}
    assert png.read_bytes()[:4] == b"\x89PNG"


def test_a_dataset_from_before_physics_version_2_loads_reports_unknown_and_refuses_a_resume(reference, tmp_path):
    config, ref = reference
    old = tmp_path / "old"
    shutil.copytree(ref, old)
    manifest = json.loads((old / "manifest.json").read_text())
    del manifest["physics_version"]
    for c in manifest["chunks"]:
        path = old / c["file"]
        with np.load(path) as a:
            arrays = {name: a[name] for name in a.files if name != "spawn_redraws"}
        with open(path, "wb") as f:
            np.savez_compressed(f, **arrays)
        c["sha256"] = stride_dataset._sha256(path)
    (old / "manifest.json").write_text(json.dumps(manifest))
    data = stride_dataset.load_dataset(str(old))
    assert "spawn_redraws" not in data and data["patch"].shape == (12, 50, 50)
    # Mixed with a new one, the array is left out rather than half there.
    assert "spawn_redraws" not in stride_dataset.load_dataset([str(ref), str(old)])
    r = subprocess.run([STRIDE, "dataset", "info", str(old), "--json"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    info = json.loads(r.stdout)
    assert info["verified"] and info["invalid_spawns"] is None and info["physics_version"] is None
    r = subprocess.run([STRIDE, "dataset", "info", str(old)], capture_output=True, text=True)
    assert r.returncode == 0 and "invalid spawns: unknown" in r.stdout, r.stdout + r.stderr
    r = datagen(config, old, check=False)
    assert r.returncode == 2
    assert str(old) in r.stderr and "no physics_version" in r.stderr and "makes physics_version 8" in r.stderr


@pytest.mark.parametrize("name", ["datagen.yaml", "datagen_train.yaml"])
def test_shipped_configs_run(name, tmp_path):
    r = subprocess.run([STRIDE, "datagen", "--config", os.path.join(ROOT, "configs", name), "--out",
                        str(tmp_path / "d"), "--samples", "1", "--chunk-size", "1", "--quiet", "--json"],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["dataset"]["complete"]
