"""What a stiff hold in front of the fall controller costs: walk-break with the oracle trigger, where DPC keeps
some robots up and every fall controller that takes over at the failure drops them.

``NAME@hold``: DPC holds from the failure until the fall detector (``hyperparams/detector.yml``) fires, then NAME
takes over (a learned policy with the last 10 observations), the way ``--trigger detector`` hands over from the
walker. Its fall rate is DPC's by construction; the question is how much contact force and motion energy the
late takeover costs against NAME taking over at the failure.

    python benchmarks/hold_gate.py [--rollouts 4] [--seed 7] [--workers 2]
"""

from __future__ import annotations

import argparse
import multiprocessing as mp

import numpy as np

from g1fall.bench.benchmark import AlgorithmSpec, make_controller
from g1fall.bench.controllers import DPC, Crouch, Walker
from g1fall.bench.detector import FallDetector, load_config
from g1fall.bench.metrics import upper_mean
from g1fall.bench.rollout import from_event, pre_event, pre_event_holder
from g1fall.bench.scenarios import WALKER, configs
from g1fall.sim.robot import World

LABELS = ("dpc", "crouch", "ours", "crouch@hold", "ours@hold")


def _run(args: tuple) -> tuple[str, dict[str, tuple[float, float, float, float]]]:
    cfg, n_rollouts, seed = args
    world, walker = World(), Walker(WALKER)
    ours, detector = make_controller(AlgorithmSpec("ours"), walker), FallDetector(load_config())
    runs = {"dpc": (DPC(), None), "crouch": (Crouch(), None), "ours": (ours, None),
            "crouch@hold": (Crouch(), DPC()), "ours@hold": (ours, DPC())}
    out: dict[str, dict[str, list]] = {label: {"fell": [], "cf": [], "e": [], "trigger": []} for label in runs}
    for r in range(n_rollouts):
        holder = walker if pre_event_holder(cfg, False) == "walker" else DPC()
        _, history = pre_event(world, holder, cfg, np.random.default_rng(cfg.seed(seed, r)))
        state, snap = world.get_state(), walker.snapshot()
        for label, (ctrl, hold) in runs.items():
            walker.restore(snap)
            arrays, _ = from_event(world, cfg, ctrl, state, history, True, hold, detector if hold else None)
            o = out[label]
            o["fell"].append(float(arrays["fell"]))
            o["trigger"].append(float(arrays["trigger_time"]))
            o["cf"].append(arrays["contact_force"])
            o["e"].append(arrays["motion_energy"])
    res = {}
    for label, o in out.items():
        fired = [t for t in o["trigger"] if not np.isnan(t)]
        res[label] = (float(np.mean(o["fell"])), float(upper_mean(np.stack(o["cf"])).mean()),
                      float(upper_mean(np.stack(o["e"])).mean()), float(np.median(fired)) if fired else np.nan)
    return f"{cfg.broken} {cfg.speed:g}", res


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rollouts", type=int, default=4)
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args()
    cfgs = configs("walk-break")
    print(f"walk-break, {len(cfgs)} configs x {args.rollouts} rollouts, seed {args.seed}: fall rate / contact force (N) "
          "/ motion energy (J) per config")
    print(f"| config | {' | '.join(LABELS)} |\n|---|{'---|' * len(LABELS)}")
    rows = []
    with mp.Pool(args.workers) as pool:
        for name, res in pool.imap(_run, [(c, args.rollouts, args.seed) for c in cfgs]):
            rows.append(res)
            cells = " | ".join(f"{res[k][0]:.0%} / {res[k][1]:.0f} / {res[k][2]:.2f}" for k in LABELS)
            print(f"| {name} | {cells} |", flush=True)
    print("\n| algorithm | fall rate | contact force (N) | motion energy (J) | median takeover after the failure (s) |")
    print("|---|---|---|---|---|")
    for k in LABELS:
        v = np.array([r[k] for r in rows])
        takeover = f"{np.nanmedian(v[:, 3]):.2f}" if k.endswith("@hold") else "0 (at the failure)"
        print(f"| {k} | {v[:, 0].mean():.0%} | {v[:, 1].mean():.1f} | {v[:, 2].mean():.2f} | {takeover} |")


if __name__ == "__main__":
    main()
