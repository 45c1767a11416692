"""What a stiff hold in front of the fall controller costs: walk-break with the oracle trigger, where DPC keeps
some robots up and every fall controller that takes over at the failure drops them.

``NAME@hold`` (``g1fall evaluate --trigger hold``): DPC holds from the failure until the fall detector
(``hyperparams/detector.yml``) fires, then NAME takes over (a learned policy with the last 10 observations), the
way ``--trigger detector`` hands over from the walker. Its fall rate is DPC's by construction; the question is how
much contact force and motion energy the late takeover costs against NAME taking over at the failure.

    python benchmarks/hold_gate.py [--rollouts 4] [--seed 7] [--workers 2]
"""

from __future__ import annotations

import argparse
import multiprocessing as mp

import numpy as np

from g1fall.bench.benchmark import AlgorithmSpec, run_config
from g1fall.bench.scenarios import configs

SPECS = (AlgorithmSpec("dpc"), AlgorithmSpec("crouch"), AlgorithmSpec("ours"), AlgorithmSpec("crouch", trigger="hold"),
         AlgorithmSpec("ours", trigger="hold"))
LABELS = tuple(spec.label for spec in SPECS)  # dpc, crouch, ours, crouch@hold, ours@hold


def _run(args: tuple) -> tuple[str, dict[str, tuple[float, float, float, float]]]:
    """(config name, {label: (fall rate, contact force, motion energy, median takeover time)})."""
    cfg, n_rollouts, seed = args
    results = run_config(cfg, SPECS, n_rollouts, seed)
    res = {}
    for label, out in results.items():
        fired = out["trigger_time"][~np.isnan(out["trigger_time"])]
        res[label] = (float(out["fell"].mean()), float(out["contact_force"].mean()), float(out["motion_energy"].mean()),
                      float(np.median(fired)) if fired.size else np.nan)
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
