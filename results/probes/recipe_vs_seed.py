# Probe: wrote results/training/recipe_vs_seed.md (the training seed moves walking-push energy more than any recipe).
"""Recipe or training seed? The fine-tunes' selection ratios side by side, from their committed selection files.

Every fine-tune since run 8 starts from run 2's 14.1M and was scored on the held-out seeds 3 and 4 (all 162
configs, 1 rollout; ``benchmarks/select_checkpoints.py``); a ratio is ours / the better of DPC and the crouch on
the same rollouts, which are the same in every run, so the ratios of different runs compare directly. Per run and
column: the mean over its checkpoints 14.6M and later and both seeds, and the range over its checkpoints of the
two seeds' mean.

    python results/probes/recipe_vs_seed.py 8 18 19 11 9 13 > results/training/recipe_vs_seed.md
"""

from __future__ import annotations

import json
import re
import sys
from pathlib import Path

import numpy as np
from selection_table import COLUMNS  # results/probes/selection_table.py: the selection files' ratio columns

TRAINING = Path(__file__).resolve().parents[1] / "training"


def checkpoints(run: int) -> dict[int, dict[str, dict[str, float]]]:
    """{step: {seed: ratios}} of run ``run``'s checkpoints (14.6M on) in its selection_oracle_*.json."""
    found = {}
    for path in sorted((TRAINING / f"run{run}").glob("selection_oracle_*.json")):
        for key, per_seed in json.loads(path.read_text()).items():
            if (m := re.fullmatch(rf"G1Fall-v0_{run}_(\d+)", key)) and int(m.group(1)) >= 14_606_272:
                found[int(m.group(1))] = per_seed
    return found


def main() -> None:
    try:
        runs = [int(a) for a in sys.argv[1:]]
    except ValueError:
        runs = []
    if not runs:
        print("usage: recipe_vs_seed.py RUN [RUN ...] (run numbers with results/training/runN/selection_oracle_*.json)",
              file=sys.stderr)
        sys.exit(2)
    per_run = {run: checkpoints(run) for run in runs}
    if missing := [run for run, found in per_run.items() if not found]:
        print(f"error: no selection_oracle_*.json with checkpoints of run {missing[0]} in "
              f"{TRAINING / f'run{missing[0]}'}", file=sys.stderr)
        sys.exit(2)
    print("Selection ratios at seeds 3 / 4 (ours / the better of DPC and the crouch; < 1: ours lower), each run's "
          "checkpoints from 14.6M on: mean over checkpoints and seeds [range over checkpoints of the seed mean]. "
          f"Written by `python results/probes/recipe_vs_seed.py {' '.join(map(str, runs))}`.\n")
    print(f"| run | training seed | checkpoints | {' | '.join(COLUMNS)} |\n|---|---|---|{'---|' * len(COLUMNS)}")
    for run, found in per_run.items():
        seed = json.loads((TRAINING / f"run{run}" / "run.json").read_text())["seed"]
        cells = []
        for col in COLUMNS:
            per_step = np.array([np.mean([v[col] for v in per_seed.values()]) for per_seed in found.values()])
            cells.append(f"{per_step.mean():.3f} [{per_step.min():.3f}, {per_step.max():.3f}]")
        span = f"{min(found) / 1e6:.1f}–{max(found) / 1e6:.1f}M ({len(found)})"
        print(f"| {run} | {seed} | {span} | {' | '.join(cells)} |")

if __name__ == "__main__":
    main()
