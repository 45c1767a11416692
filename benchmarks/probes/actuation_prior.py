# One-off probe. Finding: the a = 0 controller of the soft-crouch mapping (crouch depth, legs x0.1) is a scripted controller with less motion energy than DPC, which chose the shipped action mapping; DPC with gains x0.3 lowers contact force by itself.
"""What the action → PD mapping alone does: DPC against the untrained policy (a = 0) of an ``Actuation``.

A learned policy outputs a = 0 before it has learned anything, so with ``env.crouch`` and the gain scales of
:class:`g1fall.bench.controllers.Actuation` its starting point is a scripted controller: a soft crouch, or DPC
with softer gains. This runs that controller and DPC on the same rollouts (all configs of the scenarios).

    python benchmarks/probes/actuation_prior.py --crouch 1.2 --leg-gain-scale 0.1 [--rollouts 2] [--scenario all]
    python benchmarks/probes/actuation_prior.py --pd-gain-scale 0.3      # DPC with softened gains
"""

from __future__ import annotations

import argparse
import multiprocessing as mp

import numpy as np

from g1fall.bench.benchmark import AlgorithmSpec, run_config
from g1fall.bench.controllers import Actuation, LearnedPolicy
from g1fall.bench.metrics import METRICS
from g1fall.bench.scenarios import configs, expand
from g1fall.sim.robot import NJ, World

_WORLD: World | None = None
_PRIOR: LearnedPolicy | None = None


def _init(actuation: Actuation) -> None:
    global _WORLD, _PRIOR
    _WORLD = World()
    _PRIOR = LearnedPolicy(lambda history: np.zeros(NJ), actuation)


def _run(args: tuple) -> dict[str, list[float]]:
    cfg, rollouts, seed = args
    res = run_config(cfg, [AlgorithmSpec("dpc"), AlgorithmSpec("ours", _PRIOR)], rollouts, seed, world=_WORLD)
    return {name: [res[name][m].mean() for m in METRICS] + [res[name]["fell"].mean()] for name in res}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--crouch", type=float, default=0.0)
    ap.add_argument("--leg-gain-scale", type=float, default=1.0)
    ap.add_argument("--pd-gain-scale", type=float, default=1.0)
    ap.add_argument("--rollouts", type=int, default=2)
    ap.add_argument("--scenario", default="all")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args()
    actuation = Actuation(pd_gain_scale=args.pd_gain_scale, leg_gain_scale=args.leg_gain_scale, crouch=args.crouch)
    label = f"a = 0, crouch {args.crouch:g}, gains ×{args.pd_gain_scale:g} (legs ×{args.leg_gain_scale:g})"
    print(f"| scenario | controller | {' | '.join(METRICS)} | fall rate |\n|---|---|---|---|---|---|")
    with mp.Pool(args.workers, _init, (actuation,)) as pool:
        for scenario in expand(args.scenario):
            out = pool.map(_run, [(cfg, args.rollouts, args.seed) for cfg in configs(scenario)])
            for name, text in (("dpc", "DPC (benchmark gains)"), ("ours", label)):
                v = np.mean([o[name] for o in out], axis=0)
                print(f"| {scenario} | {text} | {v[0]:.1f} | {v[1]:.2f} | {v[2]:.3f} | {v[3]:.0%} |", flush=True)


if __name__ == "__main__":
    main()
