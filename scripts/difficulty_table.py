#!/usr/bin/env python3
"""Success rate of the trials per terrain type and difficulty (issue 13, item 5).

For each terrain type of configs/terrain.yaml and each difficulty d, makes a
small dataset of that type at exactly d with the shipped trial settings
(`stride datagen`, pushes as configured, every sample drawn across terrain:
sampling.across_features 1) and prints the mean success
(1 - risk) over its samples, as a table and optionally as JSON. Every type
should go from easy at d = 0 to impossible at d = 1, and success should not
rise with d beyond noise: each cell gives the standard error of the mean
over the level's terrains, and a rise over the level before of more than two
standard errors of the difference is marked. Success counts only the samples
whose start-goal segment crosses terrain: where no pair within the goal radius
crosses (a step too high for any pose to straddle), the sampler falls back to
level ground, which says nothing of the terrain.

  scripts/difficulty_table.py [--stride build/apps/stride] [--samples 16]
      [--trials 4] [--levels 0,0.25,0.5,0.75,1] [--types steps,gaps] [--json F]
      [--terrain configs/terrain.yaml]

Runs on all cores; 16 samples x 4 trials x 12 types x 5 levels take about
ten minutes on 2 cores. A level where the robot cannot even stand at 100
drawn starts (every spawn invalid) shows as "spawn"; one without a single
crossing sample as "none".
"""

import argparse
import json
import os
import subprocess
import sys
import tempfile

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
TYPES = ["flat", "slope", "rough", "steps", "stairs", "obstacles", "rails", "gaps", "pits",
         "walls", "stepping_stones", "mixed"]


def run_level(stride, kind, d, samples, trials, seed, workdir, terrain):
    config = os.path.join(workdir, f"{kind}_{d}.yaml")
    configs = os.path.join(ROOT, "configs")
    with open(config, "w") as f:
        f.write(f"""datagen:
  seed: {seed}
  samples: {samples}
  chunk_size: {samples}
  trials: {trials}
  robot: {os.path.join(configs, 'robots', 'anymal_c.yaml')}
  rollout: {os.path.join(configs, 'rollout.yaml')}
  terrain:
    config: {terrain}
    samples_per_terrain: 4
    difficulty: [{d}, {d}]
    mix: {{{kind}: 1}}
  sampling:
    spawn_redraws: 100
    start_attempts: 5000
    across_features: 1
""")
    out = os.path.join(workdir, f"{kind}_{d}")
    r = subprocess.run([stride, "datagen", "--config", config, "--out", out, "--json"],
                       capture_output=True, text=True)
    if r.returncode != 0:
        if "while settling at all" in r.stderr:
            return "spawn"  # no start where the robot can even stand: beyond any label
        sys.exit(f"stride datagen failed for {kind} at d = {d}:\n{r.stderr}")
    return crossing_success(out)


def crossing_segment(patch, start, goal, origin, resolution, stride_s):
    """Whether the ground along the straight start-goal segment departs more
    than 5 cm from the start's, or is unknown: the datagen's CrossesTerrain,
    read from the sample's patch (heights relative to the start, the map-pass
    window DESIGN.md defines; every goal lies within it)."""
    import numpy as np
    P = patch.shape[0]
    i0 = np.rint((start[:2] - origin) / resolution)
    first = stride_s * np.ceil((i0 - (P - 1) / 2) / stride_s - 0.5)  # ties to the lower index
    a = (start[:2] - origin) / resolution - first
    b = (goal[:2] - origin) / resolution - first
    n = 1 + int(np.ceil(np.linalg.norm(b - a) / 0.5))
    for k in range(1, n + 1):
        q = a + (b - a) * k / n
        if not (0 <= q[0] <= P - 1 and 0 <= q[1] <= P - 1):
            return True
        h = bilinear(patch, q)
        if not abs(h) <= 0.05:
            return True
    return False


def bilinear(patch, p):
    """HeightMap::HeightAt in patch cells: bilinear between cell centres, NaN
    off the patch or next to an unknown cell."""
    import numpy as np
    P = patch.shape[0]
    p = np.clip(p, 0.0, P - 1.0)
    i, j = np.minimum(np.floor(p).astype(int), P - 2)
    u, v = p - (i, j)
    c = patch[i:i + 2, j:j + 2]
    return float((1 - u) * ((1 - v) * c[0, 0] + v * c[0, 1]) + u * ((1 - v) * c[1, 0] + v * c[1, 1]))


def crossing_success(directory):
    """(mean success over the samples whose segment crosses terrain, its
    standard error, share of samples that cross), or None when none does.

    Where the sampler finds no start-goal pair across the terrain (a step too
    high to straddle), its samples fall back to uniform ones on level ground,
    which say nothing of the terrain: they are left out, and a level without
    crossing samples is one no planner's edge crosses. Samples of one terrain
    share its map, so they are not independent: the error is that of the mean
    over terrains (each terrain's mean success over its crossing samples).
    """
    import numpy as np
    with open(os.path.join(directory, "manifest.json")) as f:
        manifest = json.load(f)
    grid = manifest["config"]["terrain"]["terrain"]["map"]
    resolution = grid["resolution"]
    origin = -np.array(grid["size"]) / 2 + resolution / 2  # centre of cell (0, 0)
    stride_s = manifest["patch"]["feature_stride"]
    per_terrain, total, crossing = {}, 0, 0
    chunks = os.path.join(directory, "chunks")
    for name in sorted(os.listdir(chunks)):
        if not name.endswith(".npz"):
            continue
        with np.load(os.path.join(chunks, name)) as z:
            for patch, start, goal, t, r in zip(z["patch"], z["start"], z["goal"],
                                                z["terrain_id"], z["risk"]):
                total += 1
                if crossing_segment(patch, start.astype(float), goal.astype(float), origin,
                                    resolution, stride_s):
                    crossing += 1
                    per_terrain.setdefault(int(t), []).append(1.0 - float(r))
    if crossing == 0:
        return None
    means = np.array([np.mean(v) for v in per_terrain.values()])
    success = float(np.mean(np.concatenate([np.array(v) for v in per_terrain.values()])))
    error = float(np.std(means, ddof=1) / np.sqrt(len(means))) if len(means) > 1 else float("nan")
    return success, error, crossing / total


def rises(row):
    """Levels where success rises over the level before by more than noise:
    two standard errors of the difference (a one-sided 2.3 % false alarm per
    pair when the two are alike)."""
    out = []
    for k in range(1, len(row)):
        if not isinstance(row[k - 1], tuple) or not isinstance(row[k], tuple):
            continue
        (s0, e0, _), (s1, e1, _) = row[k - 1], row[k]
        if s1 - s0 > 2.0 * (e0 * e0 + e1 * e1) ** 0.5:
            out.append(k)
    return out


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--stride", default=os.path.join(ROOT, "build", "apps", "stride"))
    p.add_argument("--samples", type=int, default=16, help="samples per type and level")
    p.add_argument("--trials", type=int, default=4, help="trials K per sample")
    p.add_argument("--levels", default="0,0.25,0.5,0.75,1")
    p.add_argument("--types", default=",".join(TYPES))
    p.add_argument("--seed", type=int, default=7)
    p.add_argument("--terrain", default=os.path.join(ROOT, "configs", "terrain.yaml"),
                   help="terrain config whose ranges are measured (default: the shipped one)")
    p.add_argument("--json", help="also write the table here")
    a = p.parse_args()
    if a.samples < 1 or a.trials < 1:
        sys.exit("--samples and --trials must be at least 1")
    levels = [float(x) for x in a.levels.split(",")]
    if any(not 0.0 <= d <= 1.0 for d in levels):
        sys.exit("--levels: each difficulty must lie in [0, 1]")
    types = a.types.split(",")
    unknown = [t for t in types if t not in TYPES]
    if unknown:
        sys.exit(f"--types: unknown {', '.join(unknown)}; known: {', '.join(TYPES)}")
    if not os.access(a.stride, os.X_OK):
        sys.exit(f"{a.stride}: not an executable; build first (scripts/build.sh)")
    table, errors, shares, flagged = {}, {}, {}, {}
    print("success % over the samples that cross terrain (standard error over terrains; share "
          "of samples that cross)")
    print("^ marks a rise over the level before by more than two standard errors; 'none': no "
          "start-goal pair across it; 'spawn': no start where the robot stands")
    print(f"{'type':16s}" + "".join(f"{'d=' + format(d, 'g'):>16s}" for d in levels))
    with tempfile.TemporaryDirectory() as work:
        for kind in types:
            row = [run_level(a.stride, kind, d, a.samples, a.trials, a.seed, work,
                             os.path.abspath(a.terrain)) for d in levels]
            up = rises(row)
            keys = [format(d, "g") for d in levels]
            cell = lambda r, i: r[i] if isinstance(r, tuple) else r
            table[kind] = dict(zip(keys, [cell(r, 0) for r in row]))
            errors[kind] = dict(zip(keys, [cell(r, 1) for r in row]))
            shares[kind] = dict(zip(keys, [cell(r, 2) for r in row]))
            flagged[kind] = [keys[k] for k in up]
            cells = []
            for k, r in enumerate(row):
                if not isinstance(r, tuple):
                    cells.append(f"{r or 'none':>16s}")
                else:
                    mark = "^" if k in up else " "
                    cells.append(f"{100 * r[0]:5.0f}({100 * r[1]:2.0f};{100 * r[2]:3.0f}%){mark}"
                                 .rjust(16))
            print(f"{kind:16s}" + "".join(cells), flush=True)
    rising = [k for k, v in flagged.items() if v]
    print("success rises with d beyond noise: " + (", ".join(rising) if rising else "nowhere"))
    if a.json:
        with open(a.json, "w") as f:
            json.dump({"samples": a.samples, "trials": a.trials, "success": table,
                       "standard_error": errors, "crossing_share": shares,
                       "rises_beyond_noise": flagged}, f, indent=1)


if __name__ == "__main__":
    main()
