# One-off probe. Finding: a perfect fall predictor would leave ours@det 6-13 % less contact force and 10-19 % less motion energy: an upper bound, not a result (results/detector/ideal_gate.md).
"""What a perfect fall predictor could give a deployed fall controller: an upper bound, measured, not a result.

Deployed, the walker keeps control until a detector says "falling" (``--trigger detector``). A detector that knew
the future would leave the walker in control in every rollout it rides out and hand over at the event in every
other. ``X@ideal`` is that composite, built per rollout from rollouts that were run anyway: Baseline's (the walker
left running) where Baseline does not fall, X's with the oracle trigger (X takes over at the event) where it does.
Every fall controller gets the same gate, so ``ours@ideal`` against ``crouch@ideal`` and ``dpc@ideal`` says
whether learning still wins behind a perfect predictor, and ``ours@ideal`` against ``ours@det`` how much a better
predictor than the deployment detector (``hyperparams/detector.yml``) could be worth.

Each (config, seed) is one rollout (``run_config`` with 1 rollout at that seed); a config's value is the mean of its
rollouts' upper means (the benchmark pools rollouts before the top 5 %, so its numbers differ slightly).

    python benchmarks/probes/ideal_gate.py [--scenarios stance-push,walk-push,walk-break] [--seeds 7,8] [--workers 2]
        [--policy FILE.onnx] [--every N] [--out FILE.json]

Per scenario: mean contact force, motion energy and fall rate of every entry, and the share of configs in which
``ours@ideal`` is not beaten (ties count: where the walker stands, every ``@ideal`` entry is Baseline's rollout)
and strictly lowest, against Baseline, the oracle entries and the other ``@ideal`` entries, then ``ours@det``;
and, over the rollouts in which the walker falls (the falls a predictor hands over), the fall controllers at the
event side by side. ``--out``: every rollout's values as JSON.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import sys
from pathlib import Path

import numpy as np

from g1fall.bench.benchmark import AlgorithmSpec, check_policies, run_config
from g1fall.bench.scenarios import SCENARIOS, configs

FALL_CONTROLLERS = ("ztc", "dpc", "crouch", "ours")


def specs(policy: str = "") -> tuple[AlgorithmSpec, ...]:
    """Baseline, every fall controller at the event, and the crouch and ours under the deployment detector."""
    return (AlgorithmSpec("baseline"), AlgorithmSpec("ztc"), AlgorithmSpec("dpc"), AlgorithmSpec("crouch"),
            AlgorithmSpec("ours", policy), AlgorithmSpec("crouch", trigger="detector"),
            AlgorithmSpec("ours", policy, trigger="detector"))


def ideal(rollout: dict[str, tuple[float, float, float]]) -> dict[str, tuple[float, float, float]]:
    """``rollout``: {label: (fell, contact force, motion energy)} of one rollout; adds ``X@ideal`` for every fall
    controller X: Baseline's rollout where Baseline stands, X's at the event where Baseline falls."""
    out = dict(rollout)
    walker_falls = rollout["baseline"][0] > 0
    for name in FALL_CONTROLLERS:
        out[f"{name}@ideal"] = rollout[name] if walker_falls else rollout["baseline"]
    return out


def _run(args: tuple) -> tuple[str, str, dict[str, tuple[float, float, float]]]:
    """(scenario, config name, {label: (fell, contact force, motion energy)}) of one rollout, ``@ideal`` included."""
    cfg, seed, policy = args
    results = run_config(cfg, specs(policy), 1, seed)
    rollout = {label: (float(out["fell"].mean()), float(out["contact_force"].mean()),
                       float(out["motion_energy"].mean())) for label, out in results.items()}
    return cfg.scenario, cfg.id, ideal(rollout)


def shares(per_config: dict[str, np.ndarray], rivals: list[str], metric: int) -> tuple[float, float]:
    """(not beaten, strictly lowest): the share of configs in which ``ours@ideal`` is ≤ / < every rival on
    ``metric`` (1: contact force, 2: motion energy); ``per_config``: {label: (configs, 3) means}."""
    ours = per_config["ours@ideal"][:, metric]
    others = np.stack([per_config[r][:, metric] for r in rivals])
    return float((ours <= others.min(axis=0) + 1e-9).mean()), float((ours < others.min(axis=0) - 1e-9).mean())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenarios", default=",".join(SCENARIOS), help=", ".join(SCENARIOS))
    ap.add_argument("--seeds", default="7,8", help="one rollout per config and seed")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--policy", default="", help="ours: an exported .onnx (default: the shipped policy)")
    ap.add_argument("--every", type=int, default=1, help="every N-th config of each scenario (1: all)")
    ap.add_argument("--out", type=Path, help="write every rollout's (fell, contact force, motion energy) here")
    args = ap.parse_args()
    try:  # bad input: one line, exit 2
        scenarios = args.scenarios.split(",")
        if bad := [s for s in scenarios if s not in SCENARIOS]:
            raise ValueError(f"unknown scenario '{bad[0]}'; accepted: {', '.join(SCENARIOS)}")
        try:
            seeds = [int(s) for s in args.seeds.split(",")]
        except ValueError:
            raise ValueError(f"bad --seeds '{args.seeds}'; accepted: comma-separated integers, e.g. 7,8") from None
        if args.workers < 1 or args.every < 1:
            raise ValueError(f"bad --workers {args.workers} or --every {args.every}; accepted: integers >= 1")
        check_policies(specs(args.policy))
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        sys.exit(2)
    jobs = [(c, seed, args.policy) for s in scenarios for c in configs(s)[:: args.every] for seed in seeds]
    print(f"{len(jobs)} rollouts ({', '.join(scenarios)}; seeds {args.seeds}; ours {args.policy or 'shipped'})",
          file=sys.stderr)
    found: dict[str, dict[str, list]] = {s: {} for s in scenarios}
    with mp.Pool(args.workers) as pool:
        for i, (scenario, name, rollout) in enumerate(pool.imap(_run, jobs), 1):
            found[scenario].setdefault(name, []).append(rollout)
            if i % 50 == 0 or i == len(jobs):
                print(f"{i} / {len(jobs)} rollouts", file=sys.stderr, flush=True)
    for scenario in scenarios:
        per_config = {label: np.array([np.mean([r[label] for r in rollouts], axis=0)
                                       for rollouts in found[scenario].values()])
                      for label in next(iter(found[scenario].values()))[0]}
        n = len(found[scenario])
        print(f"\n### {scenario}: {n} configs x {len(seeds)} rollouts\n")
        print("| entry | contact force (N) | motion energy (J) | fall rate |\n|---|---|---|---|")
        for label, v in per_config.items():
            print(f"| {label} | {v[:, 1].mean():.1f} | {v[:, 2].mean():.2f} | {v[:, 0].mean():.0%} |")
        oracle = ["baseline", *[f for f in FALL_CONTROLLERS if f != "ours"]]
        groups = {"Baseline and the fall controllers at the event": oracle,
                  "the other @ideal entries": [f"{f}@ideal" for f in FALL_CONTROLLERS if f != "ours"],
                  "all of the above": oracle + [f"{f}@ideal" for f in FALL_CONTROLLERS if f != "ours"],
                  "ours@det (the deployment detector)": ["ours@det"]}
        print("\n| ours@ideal against | CF: not beaten / strictly lowest | E: not beaten / strictly lowest |")
        print("|---|---|---|")
        for title, rivals in groups.items():
            cf, e = shares(per_config, rivals, 1), shares(per_config, rivals, 2)
            print(f"| {title} | {cf[0]:.0%} / {cf[1]:.0%} | {e[0]:.0%} / {e[1]:.0%} |")
        falls = [r for rollouts in found[scenario].values() for r in rollouts if r["baseline"][0] > 0]
        if not falls:
            continue
        print(f"\nThe {len(falls)} rollouts in which the walker falls, each fall controller at the event (mean; the "
              "share of these rollouts in which it is the lowest of the four):\n")
        print("| fall controller | contact force (N) | lowest in | motion energy (J) | lowest in |\n|---|---|---|---|---|")
        values = np.array([[r[f] for f in FALL_CONTROLLERS] for r in falls])  # (rollouts, controllers, 3)
        for i, name in enumerate(FALL_CONTROLLERS):
            low = [float((values[:, i, m] <= values[:, :, m].min(axis=1)).mean()) for m in (1, 2)]
            print(f"| {name} | {values[:, i, 1].mean():.1f} | {low[0]:.0%} | {values[:, i, 2].mean():.2f} | {low[1]:.0%} |")
    if args.out:
        args.out.write_text(json.dumps({"seeds": seeds, "policy": args.policy or "shipped", "rollouts": found}))


if __name__ == "__main__":
    main()
