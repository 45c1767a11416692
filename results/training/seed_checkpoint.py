"""Put run 2's best model (14,106,272 steps, results/lineage/run2) into a new run folder as its first checkpoint, for fine_tune_shipped.sh.

    python results/training/seed_checkpoint.py RECIPE RUN_DIR [--hold-mean M] [--hold-log-std L]

A recipe of the shipped 29-action mapping gets the files copied; one with more actions (env.leg_gain_max > 0, the
hold action) gets the model widened (g1fall.learn.train.widen_checkpoint): the hold action starts at mean M
(default 0: released at the first tick it may, the old policy from there; runs 15-17: 1, DPC's hold) with
log-std L (default -0.5).
"""

from __future__ import annotations

import argparse
import shutil
import sys
from pathlib import Path

from g1fall.learn import config as config_mod
from g1fall.learn.train import TrainError, widen_checkpoint

SRC = Path(__file__).resolve().parents[1] / "lineage" / "run2"
STEPS = 14106272


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("recipe")
    ap.add_argument("run_dir", type=Path)
    ap.add_argument("--hold-mean", type=float, default=0.0)
    # std 0.61 by default: wider than the trained joints' (0.09-0.36), so that other holds are tried from the start
    ap.add_argument("--hold-log-std", type=float, default=-0.5)
    args = ap.parse_args()
    cfg, run = config_mod.load(args.recipe), args.run_dir
    model, stats = SRC / "best_model.zip", SRC / "best_vecnormalize.npz"
    if cfg.env.actuation.has_hold:
        widen_checkpoint(model, stats, cfg, run, new_log_std=args.hold_log_std, new_mean=args.hold_mean)
    else:
        (run / "checkpoints").mkdir(parents=True, exist_ok=True)
        shutil.copy(model, run / "checkpoints" / f"model_{STEPS}_steps.zip")
        shutil.copy(stats, run / "checkpoints" / f"model_vecnormalize_{STEPS}_steps.npz")
    return 0


if __name__ == "__main__":
    try:
        sys.exit(main())
    except (config_mod.ConfigError, TrainError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        sys.exit(2)
