"""selection_rule.md's pick for one ablation run: the candidate checkpoint (a step >= FIRST, the first at p = 1, with
a model file) with the lowest ``score_vs_scripted`` in the run's eval.csv; a tie goes to the later step. Prints the
step, or nothing while no candidate has been evaluated yet.

    .venv/bin/python results/ablation/pick.py logs/ablation/full/seed0/ppo/G1Fall-v0_1 [--also SNAPSHOT_DIR]
"""

from __future__ import annotations

import argparse
import csv
import re
import sys
from pathlib import Path

FIRST = 2_500_000  # the curriculum reaches p = 1 at half of the 5M budget (progress_fraction 0.5)


def steps_with_model(run: Path, snapshot: Path | None) -> set[int]:
    """Steps of the run's checkpoints, and of the candidates an earlier snapshot exported (their checkpoints gone)."""
    have = {int(m.group(1)) for p in (run / "checkpoints").glob("model_*_steps.zip")
            if (m := re.fullmatch(r"model_(\d+)_steps\.zip", p.name))}
    if snapshot is not None:
        have |= {int(m.group(1)) for p in snapshot.glob("candidate_*.onnx")
                 if (m := re.fullmatch(r"candidate_(\d+)\.onnx", p.name))}
    return have


def pick(run: Path, snapshot: Path | None = None) -> int | None:
    have = steps_with_model(run, snapshot)
    best: tuple[int, float] | None = None
    with open(run / "eval.csv", newline="") as f:
        for row in csv.DictReader(f):
            step, score = int(float(row["timesteps"])), float(row["score_vs_scripted"])
            if step >= FIRST and step in have and (best is None or score <= best[1]):
                best = (step, score)
    return best[0] if best else None


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run", type=Path)
    ap.add_argument("--also", type=Path, default=None, help="a snapshot folder whose candidate_<step>.onnx count too")
    args = ap.parse_args()
    if not (args.run / "eval.csv").is_file():
        sys.exit(f"bad run '{args.run}': no eval.csv; accepted: a run folder of results/ablation/start.sh")
    step = pick(args.run, args.also)
    print("" if step is None else step)


if __name__ == "__main__":
    main()
