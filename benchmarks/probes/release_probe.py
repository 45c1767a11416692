# One-off probe. Finding: no pelvis-IMU tilt-threshold rule fires sooner than detector.yml's without more false alarms, and release.yml's faster rule lets go of DPC's hold early (results/detector/walker_probe_seeds3-4.md, results/standing/).
"""When can a stiff hold let go? DPC's pelvis IMU after the event, and how early each release rule fires.

``--trigger hold`` (``benchmarks/probes/hold_gate.py``) keeps DPC's stiff hold from the event until the fall detector
fires, so it keeps up every robot DPC keeps up; but the deployment detector is tuned for the walker and fires
0.6-0.7 s after an actuator failure, so the soft fall policy inherits a robot already falling like a plank. This
probe records DPC's rollouts (projected gravity and gyro per 50 Hz tick, and whether the robot fell) and replays
a grid of detector thresholds over them offline: per rule, the share of DPC's standing rollouts it would release
(each one a robot dropped) and the median release time in its falling ones.

``--holder walker`` asks the deployment detector's question instead: the walker's rollouts from the event
(Baseline's), where a rule that fires in a rollout the walker rides out hands a standing robot to a fall controller
(a false alarm), and the median time from the event to the rule firing in the walker's falls is the latency a fall
controller takes over with (``benchmarks/probes/ideal_gate.py``: what a shorter one could be worth).

    python benchmarks/probes/release_probe.py [--scenarios walk-break,walk-push] [--rollouts 4] [--seeds 3,4] [--holder dpc]
"""

from __future__ import annotations

import argparse
import itertools
import multiprocessing as mp
import sys

import numpy as np

from g1fall.bench.benchmark import AlgorithmSpec, replay
from g1fall.bench.detector import DEFAULT_FILE, RELEASE_FILE, DetectorConfig, FallDetector, load_config, tilt_of
from g1fall.bench.scenarios import SCENARIOS, configs
from g1fall.sim.robot import CONTROL_DT, World

TILT_MIN = (0.05, 0.075, 0.1, 0.15, 0.25)  # rad
TILT_RATE_MIN = (0.2, 0.3, 0.5, 1.0)  # rad/s
TILT_MAX = (0.3, 0.4, 0.6)  # rad
CONSECUTIVE = (1, 2, 3)


HOLDERS = {"dpc": "DPC", "walker": "the walker"}  # --holder: who holds from the event (the walker: Baseline's rollout)


def _record(args: tuple) -> list[tuple[str, str, np.ndarray, np.ndarray, bool]]:
    """The holder's rollouts of one config: (scenario, config id, projected gravity (T, 3), gyro (T, 3), fell)."""
    cfg, n_rollouts, seed, holder = args
    world = World()
    out = []
    for r in range(n_rollouts):
        grav, gyro = [], []

        def on_tick(k: int, ticks: int) -> None:
            grav.append(world.projected_gravity().copy())
            gyro.append(world.data.qvel[3:6].copy())

        arrays = replay(cfg, AlgorithmSpec("baseline" if holder == "walker" else "dpc"), seed, r, world,
                        on_tick=on_tick)
        out.append((cfg.scenario, cfg.id, np.array(grav), np.array(gyro), bool(arrays["fell"])))
    return out


def release_tick(rule: DetectorConfig, grav: np.ndarray, gyro: np.ndarray) -> int | None:
    """The first tick the rule fires on (None: never)."""
    det = FallDetector(rule)
    for k in range(len(grav)):
        if det.update(grav[k], gyro[k]):
            return k
    return None


def fail(message: str) -> None:
    print(f"error: {message}", file=sys.stderr)
    sys.exit(2)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenarios", default="walk-break,walk-push")
    ap.add_argument("--rollouts", type=int, default=4)
    ap.add_argument("--seeds", default="3,4")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--holder", default="dpc", help="who holds from the event: dpc (the hold's release rule) or "
                    "walker (the deployment detector)")
    ap.add_argument("--top", type=int, default=15, help="rules printed, fewest dropped robots then earliest (and the "
                    "rules of hyperparams/release.yml and detector.yml wherever they rank)")
    args = ap.parse_args()
    scenarios = args.scenarios.split(",")
    bad = [s for s in scenarios if s not in SCENARIOS]
    if bad:
        fail(f"bad --scenarios value '{','.join(bad)}'; accepted: {', '.join(SCENARIOS)}")
    if args.holder not in HOLDERS:
        fail(f"bad --holder '{args.holder}'; accepted: {', '.join(HOLDERS)}")
    if args.rollouts < 1:
        fail(f"bad --rollouts {args.rollouts}; accepted: an integer >= 1")
    try:
        seeds = [int(s) for s in args.seeds.split(",")]
    except ValueError:
        fail(f"bad --seeds '{args.seeds}'; accepted: comma-separated integers")
    tasks = [(c, args.rollouts, s, args.holder) for s in seeds for sc in scenarios for c in configs(sc)]
    with mp.Pool(args.workers) as pool:
        runs = [x for chunk in pool.imap(_record, tasks) for x in chunk]
    print(f"`python benchmarks/probes/release_probe.py --scenarios {args.scenarios} --rollouts {args.rollouts} --seeds "
          f"{args.seeds} --top {args.top} --holder {args.holder}`\n")
    who = HOLDERS[args.holder]
    print(f"{who[0].upper() + who[1:]} from the event, {len(runs)} rollouts ({', '.join(scenarios)}; seeds {args.seeds}, {args.rollouts} "
          "each per config)")
    for sc in scenarios:
        fell = [r[4] for r in runs if r[0] == sc]
        stood = [max(map(tilt_of, g)) for s, _, g, _, f in runs if s == sc and not f]
        peak = f", the standing ones tilted at most {max(stood):.3f} rad" if stood else ""
        print(f"- {sc}: {who} fell in {np.mean(fell):.0%} of {len(fell)}{peak}")
    rules = [DetectorConfig(tilt_max=mx, tilt_min=mn, tilt_rate_min=rt, consecutive=c)
             for mx, mn, rt, c in itertools.product(TILT_MAX, TILT_MIN, TILT_RATE_MIN, CONSECUTIVE) if mn <= mx]
    references = {load_config(RELEASE_FILE): "release.yml", load_config(DEFAULT_FILE): "detector.yml"}
    rules += [r for r in references if r not in rules]
    rows = []
    for rule in rules:
        row = {"rule": rule}
        for sc in scenarios:
            stood = [release_tick(rule, g, w) for s, _, g, w, f in runs if s == sc and not f]
            fell = [release_tick(rule, g, w) for s, _, g, w, f in runs if s == sc and f]
            row[sc] = (sum(t is not None for t in stood), len(stood),
                       np.median([CONTROL_DT * t if t is not None else np.inf for t in fell]) if fell else np.nan,
                       sum(t is None for t in fell))
        rows.append(row)
    rows.sort(key=lambda r: (sum(r[sc][0] for sc in scenarios), sum(r[sc][2] for sc in scenarios)))
    fewest = min(sum(r[sc][0] for sc in scenarios) for r in rows)
    print(f"- the fewest standing rollouts any rule of the grid releases: {fewest}")
    head = " | ".join(f"{sc}: stood rollouts released / median release in falls (s) / falls never released"
                      for sc in scenarios)
    print(f"\n| tilt_max | tilt_min | tilt_rate_min | consecutive | {head} |")
    print(f"|---|---|---|---|{'---|' * len(scenarios)}")
    for i, row in enumerate(rows):
        r = row["rule"]
        if i >= args.top and r not in references:
            continue
        cells = " | ".join(f"{row[sc][0]}/{row[sc][1]} / {row[sc][2]:.2f} / {row[sc][3]}" for sc in scenarios)
        tag = f" ({references[r]})" if r in references else ""
        print(f"| {r.tilt_max:g} | {r.tilt_min:g} | {r.tilt_rate_min:g} | {r.consecutive}{tag} | {cells} |")


if __name__ == "__main__":
    main()
