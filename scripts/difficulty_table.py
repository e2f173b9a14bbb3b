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
standard errors of the difference is marked.

  scripts/difficulty_table.py [--stride build/apps/stride] [--samples 16]
      [--trials 4] [--levels 0,0.25,0.5,0.75,1] [--types steps,gaps] [--json F]

Runs on all cores; 16 samples x 4 trials x 12 types x 5 levels take about
ten minutes on 2 cores. A level where the robot cannot even stand at 100
drawn starts (every spawn invalid) shows as "spawn" (null in the JSON).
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


def run_level(stride, kind, d, samples, trials, seed, workdir):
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
    config: {os.path.join(configs, 'terrain.yaml')}
    samples_per_terrain: 4
    difficulty: [{d}, {d}]
    mix: {{{kind}: 1}}
  sampling:
    spawn_redraws: 100
    across_features: 1
""")
    out = os.path.join(workdir, f"{kind}_{d}")
    r = subprocess.run([stride, "datagen", "--config", config, "--out", out, "--json"],
                       capture_output=True, text=True)
    if r.returncode != 0:
        if "while settling at all" in r.stderr:
            return None  # no start where the robot can even stand: beyond any label
        sys.exit(f"stride datagen failed for {kind} at d = {d}:\n{r.stderr}")
    info = subprocess.run([stride, "dataset", "info", out, "--json"], capture_output=True,
                          text=True, check=True)
    per_type = json.loads(info.stdout)["per_type"][kind]
    return 1.0 - per_type["risk_mean"], standard_error(out)


def standard_error(directory):
    """Standard error of the mean success over the samples of a level.

    Samples of one terrain share its map, so they are not independent: the
    error is that of the mean over terrains (each terrain's mean success).
    """
    import numpy as np
    per_terrain = {}
    for name in sorted(os.listdir(directory)):
        if name.endswith(".npz"):
            with np.load(os.path.join(directory, name)) as z:
                for t, r in zip(z["terrain_id"], z["risk"]):
                    per_terrain.setdefault(int(t), []).append(1.0 - float(r))
    means = np.array([np.mean(v) for v in per_terrain.values()])
    if len(means) < 2:
        return float("nan")
    return float(np.std(means, ddof=1) / np.sqrt(len(means)))


def rises(row):
    """Levels where success rises over the level before by more than noise:
    two standard errors of the difference (a one-sided 2.3 % false alarm per
    pair when the two are alike)."""
    out = []
    for k in range(1, len(row)):
        if row[k - 1] is None or row[k] is None:
            continue
        (s0, e0), (s1, e1) = row[k - 1], row[k]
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
    table, errors, flagged = {}, {}, {}
    print("success % (standard error over terrains); ^ marks a rise over the level before by "
          "more than two standard errors")
    print(f"{'type':16s}" + "".join(f"{'d=' + format(d, 'g'):>12s}" for d in levels))
    with tempfile.TemporaryDirectory() as work:
        for kind in types:
            row = [run_level(a.stride, kind, d, a.samples, a.trials, a.seed, work) for d in levels]
            up = rises(row)
            keys = [format(d, "g") for d in levels]
            table[kind] = dict(zip(keys, [r[0] if r else None for r in row]))
            errors[kind] = dict(zip(keys, [r[1] if r else None for r in row]))
            flagged[kind] = [keys[k] for k in up]
            cells = []
            for k, r in enumerate(row):
                if r is None:
                    cells.append(f"{'spawn':>12s}")
                else:
                    cells.append(f"{100 * r[0]:6.0f}({100 * r[1]:2.0f}){'^' if k in up else ' '}"
                                 .rjust(12))
            print(f"{kind:16s}" + "".join(cells), flush=True)
    rising = [k for k, v in flagged.items() if v]
    print("success rises with d beyond noise: " + (", ".join(rising) if rising else "nowhere"))
    if a.json:
        with open(a.json, "w") as f:
            json.dump({"samples": a.samples, "trials": a.trials, "success": table,
                       "standard_error": errors, "rises_beyond_noise": flagged}, f, indent=1)


if __name__ == "__main__":
    main()
