"""Put run 2's best model (14,106,272 steps) into a new run folder as its first checkpoint, for fine_tune_shipped.sh.

    python results/training/seed_checkpoint.py RECIPE RUN_DIR

A recipe of the shipped 29-action mapping gets the files copied; one with more actions (env.leg_gain_max > 0, the
stiffness action) gets the model widened (g1fall.learn.train.widen_checkpoint: the new action entries start at
mean 0, i.e. the same policy, and log-std NEW_LOG_STD).
"""

from __future__ import annotations

import shutil
import sys
from pathlib import Path

from g1fall.learn import config as config_mod
from g1fall.learn.train import TrainError, widen_checkpoint

SRC = Path(__file__).resolve().parent / "run2"
STEPS = 14106272
# the stiffness action's log-std at the start (std 0.61): wider than the trained joints' (std 0.09-0.36), so that
# stiff legs (s near 1) are tried from the first rollouts
NEW_LOG_STD = -0.5


def main(recipe: str, run_dir: str) -> int:
    cfg, run = config_mod.load(recipe), Path(run_dir)
    model, stats = SRC / "best_model.zip", SRC / "best_vecnormalize.pkl"
    if cfg.env.actuation.stiffness:
        widen_checkpoint(model, stats, cfg, run, new_log_std=NEW_LOG_STD)
    else:
        (run / "checkpoints").mkdir(parents=True, exist_ok=True)
        shutil.copy(model, run / "checkpoints" / f"model_{STEPS}_steps.zip")
        shutil.copy(stats, run / "checkpoints" / f"model_vecnormalize_{STEPS}_steps.pkl")
    return 0


if __name__ == "__main__":
    if len(sys.argv) != 3:
        sys.exit(f"usage: {sys.argv[0]} RECIPE RUN_DIR")
    try:
        sys.exit(main(*sys.argv[1:]))
    except (config_mod.ConfigError, TrainError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        sys.exit(2)
