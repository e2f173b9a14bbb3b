"""Reads a stride dataset directory (DESIGN.md, "Dataset") into numpy arrays.

    from stride_dataset import load_dataset, StrideDataset
    data = load_dataset("out/dataset")          # dict of concatenated arrays
    data["patch"].shape                         # (n, P, P) float32
    torch_ds = StrideDataset("out/dataset")     # a torch.utils.data.Dataset

Chunks are found through manifest.json and checked against its sha256 sums.
The format is docs/dataset_format.md.
"""
from __future__ import annotations

import hashlib
import json
import os
from typing import Dict, Iterable, List, Optional

import numpy as np

ARRAYS = ("patch", "start", "goal", "time", "energy", "risk", "n_success", "outcome",
          "terrain_id", "terrain_type", "difficulty", "index")
# Arrays that datasets of older physics versions lack: loaded when every chunk
# has them, else left out. spawn_redraws (physics version 2): start and goal
# redraws a sample needed after invalid spawns, uint8 saturating at 255.
OPTIONAL_ARRAYS = ("spawn_redraws",)


class DatasetError(ValueError):
    """A dataset directory that is missing, incomplete or corrupt."""


def read_manifest(directory: str) -> dict:
    path = os.path.join(directory, "manifest.json")
    try:
        with open(path, "r", encoding="utf-8") as f:
            manifest = json.load(f)
    except FileNotFoundError:
        raise DatasetError(f"{directory}: no manifest.json (not a stride dataset directory)") from None
    except json.JSONDecodeError as e:
        raise DatasetError(f"{path}: not valid JSON: {e}") from None
    if manifest.get("format") != "stride-dataset/1":
        raise DatasetError(f"{path}: unknown format {manifest.get('format')!r}")
    return manifest


def _sha256(path: str) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def load_dataset(directories, verify: bool = True, require_complete: bool = True) -> Dict[str, np.ndarray]:
    """Concatenates the arrays of every chunk of one or more dataset directories.

    Adds `source` (int, which directory) and, per directory, nothing else: the
    manifests are in `load_manifests`. An array of OPTIONAL_ARRAYS is in the
    result only when every chunk has it. Raises DatasetError on a missing or
    corrupt chunk, or (with require_complete) on an incomplete dataset.
    """
    if isinstance(directories, (str, os.PathLike)):
        directories = [directories]
    parts: Dict[str, List[np.ndarray]] = {name: [] for name in ARRAYS + OPTIONAL_ARRAYS}
    missing_optional = set()
    parts["source"] = []
    patch_size = None
    for source, directory in enumerate(directories):
        manifest = read_manifest(directory)
        if require_complete and not manifest.get("complete", False):
            raise DatasetError(f"{directory}: {manifest['samples_completed']} of {manifest['samples_planned']} "
                               "samples complete; finish it (stride datagen resumes) or pass require_complete=False")
        size = manifest["patch"]["size"]
        if patch_size is not None and size != patch_size:
            raise DatasetError(f"{directory}: patch size {size} differs from {patch_size} of the other datasets")
        patch_size = size
        for chunk in manifest["chunks"]:
            path = os.path.join(directory, chunk["file"])
            if not os.path.exists(path):
                raise DatasetError(f"{path}: chunk listed in the manifest is missing")
            if verify and _sha256(path) != chunk["sha256"]:
                raise DatasetError(f"{path}: sha256 does not match the manifest (corrupt chunk)")
            with np.load(path) as arrays:
                for name in ARRAYS:
                    if name not in arrays.files:
                        raise DatasetError(f"{path}: chunk has no '{name}' array")
                    parts[name].append(arrays[name])
                for name in OPTIONAL_ARRAYS:
                    if name in arrays.files:
                        parts[name].append(arrays[name])
                    else:
                        missing_optional.add(name)
                parts["source"].append(np.full(len(arrays["index"]), source, dtype=np.int32))
    if not parts["index"]:
        raise DatasetError(f"{', '.join(map(str, directories))}: no chunks")
    return {name: np.concatenate(values) for name, values in parts.items() if name not in missing_optional}


def load_manifests(directories) -> List[dict]:
    if isinstance(directories, (str, os.PathLike)):
        directories = [directories]
    return [read_manifest(d) for d in directories]


try:  # PyTorch is optional for the loader.
    import torch
    from torch.utils.data import Dataset as _TorchDataset
except ImportError:  # pragma: no cover - exercised only without torch
    torch = None
    _TorchDataset = object


class StrideDataset(_TorchDataset):
    """A torch Dataset of (patch [1,P,P], start [3], goal [3], labels [3], mask [2]) samples.

    labels: time and energy normalised by `normalization` (default: the
    datasets' maxima) and risk; mask: 1 where time/energy are known (the
    sample had a success).
    """

    def __init__(self, directories, indices: Optional[Iterable[int]] = None,
                 normalization: Optional[Dict[str, float]] = None, verify: bool = True,
                 require_complete: bool = True):
        if torch is None:
            raise ImportError("StrideDataset needs PyTorch (Debian: python3-torch)")
        data = load_dataset(directories, verify=verify, require_complete=require_complete)
        manifests = load_manifests(directories)
        if normalization is None:
            normalization = {
                "time_max": max(m["label_stats"]["time_max"] for m in manifests) or 1.0,
                "energy_max": max(m["label_stats"]["energy_max"] for m in manifests) or 1.0,
            }
        self.normalization = normalization
        keep = np.arange(len(data["index"])) if indices is None else np.asarray(list(indices), dtype=np.int64)
        time = data["time"][keep] / normalization["time_max"]
        energy = data["energy"][keep] / normalization["energy_max"]
        known = ~np.isnan(time)
        self.patch = torch.from_numpy(np.ascontiguousarray(data["patch"][keep][:, None]))
        self.start = torch.from_numpy(data["start"][keep])
        self.goal = torch.from_numpy(data["goal"][keep])
        labels = np.stack([np.nan_to_num(time), np.nan_to_num(energy), data["risk"][keep]], axis=1)
        self.labels = torch.from_numpy(labels.astype(np.float32))
        self.mask = torch.from_numpy(np.stack([known, known], axis=1).astype(np.float32))
        self.terrain_id = data["terrain_id"][keep]
        self.source = data["source"][keep]
        self.terrain_type = data["terrain_type"][keep]

    def __len__(self) -> int:
        return self.patch.shape[0]

    def __getitem__(self, k):
        return self.patch[k], self.start[k], self.goal[k], self.labels[k], self.mask[k]
