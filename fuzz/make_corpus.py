#!/usr/bin/python3
"""Writes the seed corpora of the npz, dataset and yaml fuzz targets
(fuzz/corpus/<target>/), with numpy writing the files as users' tools do.
The safetensors seeds come from the target itself (make_corpus.sh).

    /usr/bin/python3 fuzz/make_corpus.py [OUT_DIR]      (default: fuzz/corpus)

Deterministic: the same numpy gives the same files.
"""
import hashlib
import io
import json
import pathlib
import sys
import zipfile

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parent.parent
OUT = pathlib.Path(sys.argv[1]) if len(sys.argv) > 1 else ROOT / "fuzz" / "corpus"
rng = np.random.default_rng(1)


def npz_bytes(arrays, compressed):
    """numpy.savez(_compressed) into memory, member times fixed (reproducible bytes)."""
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED if compressed else zipfile.ZIP_STORED) as z:
        for name, a in arrays.items():
            member = io.BytesIO()
            np.lib.format.write_array(member, np.asanyarray(a), allow_pickle=False)
            info = zipfile.ZipInfo(name + ".npy", date_time=(1980, 1, 1, 0, 0, 0))
            info.compress_type = z.compression
            z.writestr(info, member.getvalue())
    return buf.getvalue()


def npy_bytes(a, version=None):
    buf = io.BytesIO()
    np.lib.format.write_array(buf, a, version=version, allow_pickle=False)
    return buf.getvalue()


def write(target, name, data):
    d = OUT / target
    d.mkdir(parents=True, exist_ok=True)
    (d / name).write_bytes(data)


# ---- npz: map files with every map layer, in several dtypes; single arrays ----

def map_arrays(rows, cols, elevation_dtype, layer_dtype, layers, nan=False):
    e = rng.normal(0, 0.2, (rows, cols)).astype(elevation_dtype)
    if nan:
        e[0, 0] = np.nan
    a = {"elevation": e, "resolution": np.float64(0.04), "origin": np.array([-1.5, 2.25])}
    for layer in layers:
        v = rng.random((rows, cols))
        a[layer] = (v > 0.3).astype(layer_dtype) if layer_dtype in (np.uint8, np.bool_) else v.astype(layer_dtype)
    return a


ALL_LAYERS = ["steppable", "foothold", "upper_bound"]
write("npz", "map-f32-all-layers.npz", npz_bytes(map_arrays(12, 9, np.float32, np.float32, ALL_LAYERS), True))
write("npz", "map-f32-stored.npz", npz_bytes(map_arrays(5, 7, np.float32, np.float32, ["steppable"]), False))
write("npz", "map-f64-u8-layers.npz", npz_bytes(map_arrays(6, 6, np.float64, np.uint8, ALL_LAYERS), True))
write("npz", "map-bool-layers-nan.npz", npz_bytes(map_arrays(4, 11, np.float32, np.bool_, ["steppable", "foothold"], nan=True), False))
write("npz", "map-f16-elevation.npz", npz_bytes(map_arrays(3, 3, np.float16, np.float32, []), False))  # unsupported dtype
ints = map_arrays(4, 4, np.int32, np.int64, ["upper_bound"])
ints["resolution"] = np.float32(0.05)
ints["origin"] = np.array([1, 2], dtype=np.int64)
write("npz", "map-int-dtypes.npz", npz_bytes(ints, False))
for dtype in [np.float32, np.float64, np.uint8, np.int32, np.uint32, np.int64, np.uint64, np.bool_]:
    name = np.dtype(dtype).name
    write("npz", f"array-{name}.npy", npy_bytes((rng.random((2, 3)) * 10).astype(dtype)))
write("npz", "array-scalar.npy", npy_bytes(np.float64(3.5)))
write("npz", "array-3d.npy", npy_bytes(rng.random((2, 2, 2)).astype(np.float32)))
write("npz", "array-empty.npy", npy_bytes(np.zeros((0, 4), np.float32)))
write("npz", "array-v2.npy", npy_bytes(rng.random(5).astype(np.float32), version=(2, 0)))
write("npz", "array-fortran.npy", npy_bytes(np.asfortranarray(rng.random((3, 2)))))
write("npz", "array-big-endian.npy", npy_bytes(rng.random(3).astype(">f4")))

# ---- dataset: manifest, NUL, chunk 0 (see dataset_fuzz.cc) ----

def chunk_arrays(n, trials, redraws=True, no_success=False):
    time = rng.uniform(1, 9, n).astype(np.float32)
    energy = rng.uniform(10, 90, n).astype(np.float32)
    if no_success:
        time[0] = energy[0] = np.nan
    a = {
        "patch": rng.normal(0, 0.1, (n, 10, 10)).astype(np.float32),
        "start": rng.normal(0, 1, (n, 3)).astype(np.float32),
        "goal": rng.normal(0, 1, (n, 3)).astype(np.float32),
        "time": time,
        "energy": energy,
        "risk": rng.integers(0, trials + 1, n).astype(np.float32) / trials,
        "n_success": rng.integers(0, trials + 1, n).astype(np.uint8),
        "outcome": rng.integers(0, 4, (n, trials)).astype(np.uint8),
        "terrain_id": rng.integers(0, 5, n).astype(np.uint32),
        "terrain_type": rng.integers(0, 3, n).astype(np.uint8),
        "difficulty": rng.random(n).astype(np.float32),
        "index": np.arange(n, dtype=np.uint64),
    }
    if redraws:
        a["spawn_redraws"] = rng.integers(0, 3, n).astype(np.uint8)
    return a


def manifest(n, trials, planned=2, physics=True, listed=True):
    m = {
        "format": "stride-dataset/1",
        "samples_planned": n * planned,
        "chunks_planned": planned,
        "chunk_size": n,
        "trials": trials,
        "seed": 3,
        "config_hash": "0" * 64,
        "terrain_types": ["flat", "slope", "rough"],
        "patch": {"size": 10, "feature_stride": 2},
        "label_stats": {"time_max": 9.0, "energy_max": 90.0, "spawn_redraws": 2, "samples_redrawn": 1},
        "arrays": ["patch", "start", "goal", "time", "energy", "risk", "n_success", "outcome",
                   "terrain_id", "terrain_type", "difficulty", "index", "spawn_redraws"],
        "chunks": [{"index": 0, "file": "chunks/chunk-0000000.npz", "sha256": "@SHA256@",
                    "count": n}] if listed else [],
        "version": "0.1.0",
    }
    if physics:
        m["physics_version"] = 2
    return m


def dataset_input(m, chunk=None):
    data = json.dumps(m, indent=1).encode()
    return data if chunk is None else data + b"\0" + chunk


write("dataset", "complete-compressed", dataset_input(manifest(4, 2, planned=1), npz_bytes(chunk_arrays(4, 2), True)))
write("dataset", "partial-stored", dataset_input(manifest(3, 5), npz_bytes(chunk_arrays(3, 5, no_success=True), False)))
write("dataset", "before-redraws", dataset_input(manifest(2, 1, physics=False), npz_bytes(chunk_arrays(2, 1, redraws=False), True)))
write("dataset", "manifest-only", dataset_input(manifest(4, 2, listed=False)))
bad = manifest(4, 2)
bad["chunks"][0]["sha256"] = "0" * 64
write("dataset", "sha-mismatch", dataset_input(bad, npz_bytes(chunk_arrays(4, 2), False)))
write("dataset", "count-mismatch", dataset_input(manifest(5, 2), npz_bytes(chunk_arrays(4, 2), False)))

# ---- yaml: one byte naming the loader (yaml_fuzz.cc), then the text ----

LOADERS = {"robot": 0, "terrain": 1, "rollout": 2, "planner": 3, "datagen": 4}
for name, path in [("robot", "configs/robots/anymal_c.yaml"), ("terrain", "configs/terrain.yaml"),
                   ("rollout", "configs/rollout.yaml"), ("planner", "configs/planner.yaml"),
                   ("datagen", "configs/datagen.yaml"), ("datagen", "configs/datagen_train.yaml")]:
    write("yaml", f"{name}-{pathlib.Path(path).stem}.yaml", bytes([LOADERS[name]]) + (ROOT / path).read_bytes())
write("yaml", "terrain-flow-style.yaml", bytes([1]) + b"terrain: {resolution: 0.04, size: [4.0, 4.0]}\n")
write("yaml", "rollout-anchors.yaml", bytes([2]) + b"pushes: &p {enabled: false}\ntrial: {settle_time: 0.0}\n")
write("yaml", "planner-unknown-key.yaml", bytes([3]) + b"planner:\n  no_such_key: 1\n")
print(f"make_corpus: wrote {sum(1 for _ in OUT.rglob('*') if _.is_file())} files under {OUT}")
