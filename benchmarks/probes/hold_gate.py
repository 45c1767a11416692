# One-off probe. Finding: DPC's stiff hold until a release rule fires, then the policy, keeps up every robot DPC keeps up but costs ours 13-17 N of contact force after the failure; it led to --trigger hold and the shipped fault gate (results/standing/hold_gate.md).
"""What a stiff hold in front of the fall controller costs: walk-break with the oracle trigger, where DPC keeps
some robots up and every fall controller that takes over at the failure drops them.

``NAME@hold`` (``g1fall evaluate --trigger hold``): DPC holds from the event until the hold's release rule
(``hyperparams/release.yml``) fires, then NAME takes over (a learned policy with the last 10 observations), the
way ``--trigger detector`` hands over from the walker. Where the rule never fires the rollout is DPC's own; the
question is how much contact force and motion energy the late takeover costs against NAME taking over at the event.

    python benchmarks/probes/hold_gate.py [--scenario walk-break] [--rollouts 4] [--seed 7] [--workers 2] [--release FILE]
        [--policy FILE.onnx]

``--release hyperparams/detector.yml`` releases the hold with the deployment detector's thresholds instead.
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import sys
from pathlib import Path

import numpy as np

from g1fall.bench.benchmark import AlgorithmSpec, check_policies, run_config
from g1fall.bench.detector import RELEASE_FILE, load_config
from g1fall.bench.scenarios import SCENARIOS, configs


def specs(policy: str = "") -> tuple[AlgorithmSpec, ...]:
    """DPC, the crouch and ours (``policy``: an .onnx file, "" the shipped one) at the event, the last two also
    behind the hold."""
    return (AlgorithmSpec("dpc"), AlgorithmSpec("crouch"), AlgorithmSpec("ours", policy),
            AlgorithmSpec("crouch", trigger="hold"), AlgorithmSpec("ours", policy, trigger="hold"))


LABELS = tuple(spec.label for spec in specs())  # dpc, crouch, ours, crouch@hold, ours@hold


def _run(args: tuple) -> tuple[str, dict[str, tuple[float, float, float, float]]]:
    """(config name, {label: (fall rate, contact force, motion energy, median takeover time)})."""
    cfg, n_rollouts, seed, release, policy = args
    results = run_config(cfg, specs(policy), n_rollouts, seed, release=release)
    res = {}
    for label, out in results.items():
        fired = out["trigger_time"][~np.isnan(out["trigger_time"])]
        res[label] = (float(out["fell"].mean()), float(out["contact_force"].mean()), float(out["motion_energy"].mean()),
                      float(np.median(fired)) if fired.size else np.nan)
    return cfg.id, res


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="walk-break", help=", ".join(SCENARIOS))
    ap.add_argument("--rollouts", type=int, default=4)
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--release", type=Path, default=RELEASE_FILE, help="the hold's release rule (detector keys)")
    ap.add_argument("--policy", default="", help="ours: an exported .onnx (default: the shipped policy)")
    args = ap.parse_args()
    try:  # bad input: one line, exit 2 (the release file's and the policy's errors are ValueErrors too)
        if args.scenario not in SCENARIOS or args.rollouts < 1:
            raise ValueError(f"bad --scenario '{args.scenario}' or --rollouts {args.rollouts}; accepted: "
                             f"{', '.join(SCENARIOS)}, rollouts >= 1")
        release = load_config(args.release)
        check_policies(specs(args.policy))
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        sys.exit(2)
    cfgs = configs(args.scenario)
    print(f"{args.scenario}, {len(cfgs)} configs x {args.rollouts} rollouts, seed {args.seed}, hold released by "
          f"{args.release.name}, ours {args.policy or 'shipped'}: fall rate / contact force (N) / motion energy (J) "
          "per config")
    print(f"| config | {' | '.join(LABELS)} |\n|---|{'---|' * len(LABELS)}")
    rows = []
    with mp.Pool(args.workers) as pool:
        for name, res in pool.imap(_run, [(c, args.rollouts, args.seed, release, args.policy) for c in cfgs]):
            rows.append(res)
            cells = " | ".join(f"{res[k][0]:.0%} / {res[k][1]:.0f} / {res[k][2]:.2f}" for k in LABELS)
            print(f"| {name} | {cells} |", flush=True)
    print("\n| algorithm | fall rate | contact force (N) | motion energy (J) | median takeover after the event (s) |")
    print("|---|---|---|---|---|")
    for k in LABELS:
        v = np.array([r[k] for r in rows])
        takeover = f"{np.nanmedian(v[:, 3]):.2f}" if k.endswith("@hold") else "0 (at the event)"
        print(f"| {k} | {v[:, 0].mean():.0%} | {v[:, 1].mean():.1f} | {v[:, 2].mean():.2f} | {takeover} |")


if __name__ == "__main__":
    main()
