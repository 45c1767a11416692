"""Copy what a training run needs to go on elsewhere into a small committed folder.

    .venv/bin/python results/training/snapshot.py logs/ppo/G1Fall-v0_3 results/training/run3

Copies the newest checkpoint (model + VecNormalize statistics), the best model, config.yml, command.txt,
run.json and eval.csv, and gzips progress*.csv; older checkpoints in the destination are removed, so the folder
stays at one checkpoint (~3 MB). Files of the destination that the run does not have (selection tables, plots)
are left alone. Resume anywhere with

    mkdir -p logs/ppo && cp -r results/training/run3 logs/ppo/G1Fall-v0_3 && g1fall train --resume logs/ppo/G1Fall-v0_3
"""

from __future__ import annotations

import gzip
import shutil
import sys
from pathlib import Path

from g1fall.learn.runs import checkpoints

KEEP = ("best_model.zip", "best_vecnormalize.pkl", "best_score.txt", "config.yml", "command.txt", "run.json",
        "eval.csv")


def newest_checkpoint(run: Path) -> int:
    found = checkpoints(run)
    if not found:
        sys.exit(f"error: no checkpoint with VecNormalize statistics in {run / 'checkpoints'}")
    return found[-1][2]


def snapshot(run: Path, dest: Path) -> int:
    steps = newest_checkpoint(run)
    (dest / "checkpoints").mkdir(parents=True, exist_ok=True)
    for old in (dest / "checkpoints").iterdir():
        old.unlink()
    for name in (f"model_{steps}_steps.zip", f"model_vecnormalize_{steps}_steps.pkl"):
        shutil.copy2(run / "checkpoints" / name, dest / "checkpoints" / name)
    for name in KEEP:
        if (run / name).is_file():
            shutil.copy2(run / name, dest / name)
    for csv in run.glob("progress*.csv"):
        with open(csv, "rb") as src, open(dest / f"{csv.name}.gz", "wb") as raw, \
                gzip.GzipFile(fileobj=raw, mode="wb", mtime=0) as out:  # mtime 0: the same file gives the same bytes
            shutil.copyfileobj(src, out)
    return steps


if __name__ == "__main__":
    if len(sys.argv) != 3:
        sys.exit("usage: .venv/bin/python results/training/snapshot.py RUN_DIR DEST")
    print(f"checkpoint {snapshot(Path(sys.argv[1]), Path(sys.argv[2])):,} steps → {sys.argv[2]}")
