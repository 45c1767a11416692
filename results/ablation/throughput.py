"""Training throughput of the ablation's variants (variants.yml), measured side by side in one process run.

Each variant trains with its own recipe (n_envs 16, the shared vec env, no selection evaluation, no checkpoint
before the end) for ``--seconds`` of measured time per round; the clock starts at the second rollout's start (after
the first rollout and its update: env start-up, the walker bank and the first update's warm-up left out) and stops at
a later rollout's start, so each figure is whole rollout-plus-update cycles: env steps/s end to end. ``--rounds`` 2
runs the variants in order, then in reverse (ABBA), so that a drift of the machine's load weighs on all alike.
Writes one CSV row per variant and round and prints each variant's rate relative to ``full``'s (the ratio of their
mean rates). Every variant trains a few thousand env steps here: this is also the check that each one trains.

    nice -n 5 .venv/bin/python results/ablation/throughput.py --seconds 60 --out results/ablation/throughput.csv
"""

from __future__ import annotations

import argparse
import csv
import shutil
import sys
import tempfile
import time
from pathlib import Path

import yaml
from stable_baselines3.common.callbacks import BaseCallback

from g1fall.learn import config as config_mod
from g1fall.learn import train as train_mod

HERE = Path(__file__).resolve().parent
REPO = HERE.parents[1]
VARIANTS = HERE / "variants.yml"
REFERENCE = "full"


class Stopwatch(BaseCallback):
    """Times whole rollout-plus-update cycles from the second rollout's start; stops training once ``seconds``
    have been measured."""

    def __init__(self, seconds: float):
        super().__init__()
        self.seconds = seconds
        self.marks: list[tuple[float, int]] = []  # (time, env steps) at each rollout's start
        self.done = False

    def _on_rollout_start(self) -> None:
        self.marks.append((time.monotonic(), self.num_timesteps))
        if len(self.marks) >= 3 and self.marks[-1][0] - self.marks[1][0] >= self.seconds:
            self.done = True

    def _on_step(self) -> bool:
        return not self.done

    def rate(self) -> tuple[int, float]:
        (t0, s0), (t1, s1) = self.marks[1], self.marks[-1]
        return s1 - s0, t1 - t0


def variant_config(spec: dict) -> config_mod.TrainConfig:
    cfg = config_mod.load(REPO / spec["hyperparams"])
    return train_mod.apply_overrides(cfg, [*spec["params"], "train.eval_every=0",
                                           "train.checkpoint_every=1000000000"])


def main() -> None:
    variants = yaml.safe_load(VARIANTS.read_text())
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("names", nargs="*", help=f"variants (default: all of {VARIANTS.name})")
    ap.add_argument("--seconds", type=float, default=60.0, help="measured seconds per variant and round")
    ap.add_argument("--rounds", type=int, default=1, help="1: in order; 2: in order, then reversed")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", type=Path, default=HERE / "throughput.csv")
    args = ap.parse_args()
    names = args.names or list(variants)
    bad = [n for n in names if n not in variants]
    if bad or REFERENCE not in names:
        sys.exit(f"bad variants {bad or names}; accepted: names of {VARIANTS.name} ({', '.join(variants)}), "
                 f"{REFERENCE} among them")
    if not (1 <= args.rounds <= 2) or not (5 <= args.seconds <= 3600):
        sys.exit(f"bad --rounds {args.rounds} / --seconds {args.seconds:g}; accepted: 1 or 2, and 5..3600 s")
    configs = {n: variant_config(variants[n]) for n in names}  # every variant's config checked before any runs
    order = names + (names[::-1] if args.rounds == 2 else [])
    print(f"{len(order)} measurements of {args.seconds:g} s each (plus start-up and a first rollout each)", flush=True)
    rows = []
    scratch = Path(tempfile.mkdtemp(prefix="g1fall-throughput-"))
    try:
        for i, name in enumerate(order):
            watch = Stopwatch(args.seconds)
            train_mod.train(configs[name], scratch / f"{i}_{name}", seed=args.seed, timesteps=5_000_000,
                            progress_bar=False, extra_callbacks=[watch], command=f"throughput.py {name}")
            steps, seconds = watch.rate()
            rows.append({"variant": name, "round": 1 + (i >= len(names)), "env_steps": steps,
                         "seconds": round(seconds, 2), "env_steps_per_s": round(steps / seconds, 1)})
            print(f"[{i + 1}/{len(order)}] {name}: {steps:,} env steps in {seconds:.1f} s", flush=True)
    finally:
        shutil.rmtree(scratch, ignore_errors=True)
    with open(args.out, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    mean = {n: sum(r["env_steps_per_s"] for r in rows if r["variant"] == n) /
            sum(r["variant"] == n for r in rows) for n in names}
    print("| variant | throughput / full's |\n|---|---|")
    for n in names:
        print(f"| {n} | {mean[n] / mean[REFERENCE]:.2f} |")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
