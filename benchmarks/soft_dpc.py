"""Ablation: how much of our policy's gain over DPC comes from its softer PD gains alone?

Runs DPC with the fall-protection gains (the benchmark's DPC) and DPC with the gains scaled like a
policy trained with ``env.pd_gain_scale`` (Kp ×scale, Kd ×√scale), on the same rollouts.

    python benchmarks/soft_dpc.py [--scale 0.3] [--rollouts 2] [--scenario all]
"""

from __future__ import annotations

import argparse

import numpy as np

from g1fall.benchmark import AlgorithmSpec, run_config
from g1fall.controllers import DPC, fall_pd_gains
from g1fall.metrics import METRICS
from g1fall.robot import World
from g1fall.scenarios import configs, expand


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scale", type=float, default=0.3)
    ap.add_argument("--rollouts", type=int, default=2)
    ap.add_argument("--scenario", default="all")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    world = World()
    soft = AlgorithmSpec("ours", DPC(*fall_pd_gains(args.scale)))
    print(f"| scenario | DPC gains | {' | '.join(METRICS)} | fall rate |\n|---|---|---|---|---|---|")
    for scenario in expand(args.scenario):
        acc: dict[str, list] = {"dpc": [], "ours": []}
        for cfg in configs(scenario):
            res = run_config(cfg, [AlgorithmSpec("dpc"), soft], args.rollouts, args.seed, world=world)
            for name in acc:
                acc[name].append([res[name][m].mean() for m in METRICS] + [res[name]["fell"].mean()])
        for name, label in (("dpc", "×1 (benchmark DPC)"), ("ours", f"×{args.scale:g}")):
            v = np.mean(acc[name], axis=0)
            print(f"| {scenario} | {label} | {v[0]:.1f} | {v[1]:.2f} | {v[2]:.3f} | {v[3]:.0%} |", flush=True)


if __name__ == "__main__":
    main()
