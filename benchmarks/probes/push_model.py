# One-off probe. Finding: the 0.1 s half-sine push fells DPC without inverting the non-learned controllers, where the old 0.2 s constant push somersaulted them, which chose the benchmark's default push (results/push-model/).
"""Fall rate and inversion rate of the non-learned algorithms under several push models (README, "Push model").

Runs the full stance-push and walk-push grids (the paper's forces: 350 / 550 / 750 N, and 750 N walking) for
Baseline, ZTC and DPC under each push model and prints, per model and scenario, each algorithm's
``fall_rate`` and ``inverted_rate`` and whether the README's criterion holds:
DPC falls in >= 95 % of the push rollouts, the Baseline walker in most (> 50 %), and none of the three
inverts (torso up axis below −0.5) in more than 5 %.

    python benchmarks/probes/push_model.py --rollouts 2 --seed 1 --out eval/push-model
    python benchmarks/probes/push_model.py --model constant:0.2 --model half-sine:0.1

The summary of each model is written to ``OUT/<profile>_<duration>/summary.json`` (``g1fall evaluate``'s
format); ``--table FILE`` also writes the Markdown table.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from g1fall.bench.benchmark import AlgorithmSpec, BenchmarkError, evaluate
from g1fall.bench.scenarios import Grid, configs
from g1fall.sim.robot import PUSH_PROFILES

ALGORITHMS = ("baseline", "ztc", "dpc")
PUSH_SCENARIOS = ("stance-push", "walk-push")
DEFAULT_MODELS = ("constant:0.2", "constant:0.1", "constant:0.05", "half-sine:0.2", "half-sine:0.15", "half-sine:0.1")
DPC_FALL_MIN, BASELINE_FALL_MIN, INVERTED_MAX = 0.95, 0.5, 0.05


def parse_model(text: str) -> tuple[str, float]:
    profile, _, duration = text.partition(":")
    try:
        value = float(duration)
    except ValueError:
        value = float("nan")
    if profile not in PUSH_PROFILES or not 0 < value <= 2.0:
        raise argparse.ArgumentTypeError(
            f"bad push model '{text}'; accepted: PROFILE:DURATION with PROFILE one of {', '.join(PUSH_PROFILES)} "
            "and 0 < DURATION <= 2 s")
    return profile, value


def criterion(scenario_summary: dict) -> list[str]:
    """The parts of the criterion that fail in one scenario (empty: it holds). Baseline's fall rate is judged
    here per scenario; the README also pools it over both push scenarios."""
    a, failed = scenario_summary, []
    if a["dpc"]["fall_rate"] < DPC_FALL_MIN:
        failed.append("dpc falls < 95 %")
    if a["baseline"]["fall_rate"] <= BASELINE_FALL_MIN:
        failed.append("baseline falls <= 50 %")
    failed += [f"{k} inverts > 5 %" for k in ALGORITHMS if a[k]["inverted_rate"] > INVERTED_MAX]
    return failed


def table(results: dict[tuple[str, float], dict]) -> str:
    lines = ["| push model | impulse at 750 N (N·s) | scenario | Baseline fall / inverted | ZTC fall / inverted "
             "| DPC fall / inverted | criterion |", "|---|---|---|---|---|---|---|"]
    for (profile, duration), summary in results.items():
        impulse = 750.0 * duration * (2 / math.pi if profile == "half-sine" else 1.0)
        for sc in PUSH_SCENARIOS:
            a = summary[sc]
            cells = " | ".join(f"{a[k]['fall_rate']:.1%} / {a[k]['inverted_rate']:.1%}" for k in ALGORITHMS)
            failed = criterion(a)
            lines.append(f"| {profile} {duration:g} s | {impulse:.1f} | {sc} | {cells} | "
                         f"{'holds' if not failed else 'fails: ' + ', '.join(failed)} |")
    return "\n".join(lines) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--model", action="append", type=parse_model,
                    help="PROFILE:DURATION, repeatable (default: " + ", ".join(DEFAULT_MODELS) + ")")
    ap.add_argument("--rollouts", type=int, default=2)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--out", type=Path, default=Path("eval/push-model"))
    ap.add_argument("--table", type=Path, help="also write the Markdown table here")
    args = ap.parse_args()
    if args.rollouts < 1:
        ap.error(f"bad --rollouts {args.rollouts}; accepted: an integer >= 1")
    models = args.model or [parse_model(m) for m in DEFAULT_MODELS]
    specs = [AlgorithmSpec(a) for a in ALGORITHMS]
    results = {}
    for profile, duration in models:
        grid = Grid(push_duration=duration, push_profile=profile)
        cfgs = [c for sc in PUSH_SCENARIOS for c in configs(sc, grid)]
        out = args.out / f"{profile}_{duration:g}"
        try:  # resumes a killed run; a folder of other settings (or an older g1fall) is refused in one line
            results[(profile, duration)] = evaluate(cfgs, specs, args.rollouts, args.seed, out,
                                                    workers=args.workers, resume=True)
        except BenchmarkError as exc:
            ap.exit(2, f"error: {exc}\n")
        print(f"{profile} {duration:g} s done → {out}", file=sys.stderr, flush=True)
    text = table(results)
    print(text)
    if args.table:
        args.table.parent.mkdir(parents=True, exist_ok=True)
        args.table.write_text(text)


if __name__ == "__main__":
    main()
