#!/usr/bin/env python3
"""Success rate of the trials per terrain type and difficulty (issue 13, item 5).

For each terrain type of configs/terrain.yaml and each difficulty d, makes a
small dataset of that type at exactly d with the shipped trial settings
(`stride datagen`, pushes as configured, every sample drawn across terrain:
sampling.across_features 1) and prints the mean success
(1 - risk) over its samples, as a table and optionally as JSON. Every type
should go from easy at d = 0 to impossible at d = 1, and success should not
rise with d beyond noise.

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
    return 1.0 - per_type["risk_mean"]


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
    table = {}
    print(f"{'type':16s}" + "".join(f"{'d=' + format(d, 'g'):>9s}" for d in levels))
    with tempfile.TemporaryDirectory() as work:
        for kind in types:
            row = [run_level(a.stride, kind, d, a.samples, a.trials, a.seed, work) for d in levels]
            table[kind] = dict(zip([format(d, "g") for d in levels], row))
            print(f"{kind:16s}" + "".join(f"{100 * s:8.0f}%" if s is not None else f"{'spawn':>9s}"
                                          for s in row), flush=True)
    if a.json:
        with open(a.json, "w") as f:
            json.dump({"samples": a.samples, "trials": a.trials, "success": table}, f, indent=1)


if __name__ == "__main__":
    main()
