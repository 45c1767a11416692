# One-off probe. Finding: no constant hold through the shipped action mapping keeps a robot up after a 0.15 m/s actuator failure (all fall; only full-gain DPC stays up, 25-75 %) (results/standing/static_holds.md).
"""Can a static hold inside a learned policy's action mapping keep a robot up where DPC does?

Walk-break at one speed (default 0.15 m/s, where a stiff DPC stays up after some failures): DPC and the walker
(Baseline) against constant targets through the shipped policy's mapping (crouch 1.2, legs ×0.1) and softened
DPCs. If none of the mapping's holds stands, standing credit under the oracle trigger needs either stiffer legs
in the action contract or active balance (what the walker does), not a reward weight.

    python benchmarks/probes/static_holds.py [--speed 0.15] [--rollouts 4] [--seed 7] [--workers 2]
"""

from __future__ import annotations

import argparse
import multiprocessing as mp

import numpy as np

from g1fall.bench.benchmark import AlgorithmSpec, run_config
from g1fall.bench.controllers import Actuation, LearnedPolicy
from g1fall.bench.scenarios import configs
from g1fall.contract import SCRIPTED_CROUCH
from g1fall.sim.robot import DEFAULT_POSE, NJ, World


def _hold(actuation: Actuation, target: np.ndarray | None = None) -> LearnedPolicy:
    """A constant action through ``actuation``: ``target`` as near as the action range allows (None: a = 0)."""
    a = np.zeros(NJ) if target is None else (target - actuation.nominal()) / actuation.action_scale
    a = np.clip(a, -1.0, 1.0).astype(np.float32)
    return LearnedPolicy(lambda history: a, actuation)


HOLDS = {  # label: (what it is, controller factory)
    "crouch_a0": ("the shipped mapping at a = 0 (the crouch)", lambda: _hold(SCRIPTED_CROUCH)),
    "mapping_stand": ("the shipped mapping's nearest to the default pose (knees 0.2 rad short)",
                      lambda: _hold(SCRIPTED_CROUCH, DEFAULT_POSE)),
    "mapping_stand_stiff": ("the same with leg gains ×1", lambda: _hold(Actuation(crouch=1.2), DEFAULT_POSE)),
    "dpc_legs_0.1": ("DPC's pose, leg gains ×0.1", lambda: _hold(Actuation(leg_gain_scale=0.1))),
    "dpc_legs_0.3": ("DPC's pose, leg gains ×0.3", lambda: _hold(Actuation(leg_gain_scale=0.3))),
}


def _run(args: tuple) -> tuple[str, dict[str, float]]:
    cfg, rollouts, seed = args
    specs = [AlgorithmSpec("baseline"), AlgorithmSpec("dpc")]
    specs += [AlgorithmSpec(label, make(), kind="learned") for label, (_, make) in HOLDS.items()]
    res = run_config(cfg, specs, rollouts, seed, world=World())
    return cfg.broken, {label: float(r["fell"].mean()) for label, r in res.items()}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--speed", type=float, default=0.15)
    ap.add_argument("--rollouts", type=int, default=4)
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args()
    cfgs = [c for c in configs("walk-break") if abs(c.speed - args.speed) < 1e-9]
    labels = ["baseline", "dpc", *HOLDS]
    print(f"walk-break at {args.speed:g} m/s, {args.rollouts} rollouts, seed {args.seed}: fall rate per broken actuator")
    for label, (text, _) in HOLDS.items():
        print(f"  {label}: {text}")
    print(f"| actuator | {' | '.join(labels)} |\n|---|{'---|' * len(labels)}")
    with mp.Pool(args.workers) as pool:
        for broken, fell in pool.imap(_run, [(c, args.rollouts, args.seed) for c in cfgs]):
            print(f"| {broken} | {' | '.join(f'{fell[k]:.0%}' for k in labels)} |", flush=True)


if __name__ == "__main__":
    main()
