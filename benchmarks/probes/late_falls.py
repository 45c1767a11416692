# One-off probe. Finding: some walk-break rollouts DPC 'stands' inside the 3 s window are slow topples on the floor moments later (a hip-pitch failure at 0.15 m/s: pelvis down at 3.2 s); it informed the hold release rule (results/hold_gate/late_falls*.md).
"""Does DPC's stiff hold stand, or fall just after the window? Walk-break rollouts that ours falls in and DPC rides
out inside the benchmark's 3 s window, replayed with a longer one.

The walk-break target compares fall rates inside the 3 s window. A rollout DPC "stands" in may be a slow topple
that lies on the floor a moment later, while the gated policy, whose release rule let go of the same topple early,
lands inside the window. This script replays every rollout of the given configs for DPC and ours (the shipped file
unless ``--policy``) with the benchmark's window and with ``--window`` seconds, and lists the rollouts where ours falls
and DPC does not inside 3 s, with DPC's verdict over the longer window and the time its pelvis drops below 0.45 m.

    python benchmarks/probes/late_falls.py [--seeds 0,1,2] [--speeds 0.15] [--rollouts 4] [--window 6] [--policy FILE]
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import sys

import numpy as np

from g1fall.bench.benchmark import AlgorithmSpec, check_policies, replay
from g1fall.bench.metrics import FALLEN_PELVIS_Z
from g1fall.bench.scenarios import WINDOW, Grid, configs
from g1fall.sim.robot import World


def _config(args: tuple) -> list[tuple]:
    """(seed, config id, rollout, ours fell, DPC fell in the window, DPC fell in the long window, DPC drop time)."""
    cfg, seed, n_rollouts, window, policy = args
    world, out = World(), []
    for r in range(n_rollouts):
        ours = bool(replay(cfg, AlgorithmSpec("ours", policy), seed, r, world)["fell"])
        dpc = bool(replay(cfg, AlgorithmSpec("dpc"), seed, r, world)["fell"])
        if not ours or dpc:
            continue
        heights: list[float] = []
        long = bool(replay(cfg, AlgorithmSpec("dpc"), seed, r, world, window=window,
                           on_tick=lambda k, ticks: heights.append(float(world.data.qpos[2])))["fell"])
        below = np.flatnonzero(np.array(heights) < FALLEN_PELVIS_Z)
        drop = float(below[0] * world.control_dt) if below.size else float("nan")
        out.append((seed, cfg.id, r, ours, dpc, long, drop))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", default="0,1,2")
    ap.add_argument("--speeds", default="0.15")
    ap.add_argument("--rollouts", type=int, default=4)
    ap.add_argument("--window", type=float, default=6.0, help="the longer window (s)")
    ap.add_argument("--policy", default="", help="ours: an exported .onnx (default: the shipped policy)")
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args()
    try:
        seeds = [int(s) for s in args.seeds.split(",")]
        speeds = tuple(float(s) for s in args.speeds.split(","))
        if args.rollouts < 1 or not args.window > WINDOW or args.workers < 1:
            raise ValueError
    except ValueError:
        print(f"error: bad --seeds '{args.seeds}', --speeds '{args.speeds}', --rollouts {args.rollouts}, --window "
              f"{args.window} or --workers {args.workers}; accepted: comma-separated integers, comma-separated m/s, "
              f"rollouts >= 1, a window > {WINDOW:g} s, workers >= 1", file=sys.stderr)
        sys.exit(2)
    try:
        check_policies([AlgorithmSpec("ours", args.policy)])
        cfgs = configs("walk-break", Grid(speeds=speeds))
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        sys.exit(2)
    tasks = [(c, s, args.rollouts, args.window, args.policy) for s in seeds for c in cfgs]
    with mp.Pool(args.workers) as pool:
        rows = sorted(row for chunk in pool.imap(_config, tasks) for row in chunk)
    print(f"`python benchmarks/probes/late_falls.py --seeds {args.seeds} --speeds {args.speeds} --rollouts {args.rollouts} "
          f"--window {args.window:g}`{' (ours: ' + args.policy + ')' if args.policy else ''}\n")
    print(f"Walk-break at {args.speeds} m/s, {len(cfgs)} configs x {args.rollouts} rollouts per seed: the rollouts in "
          f"which ours falls and DPC rides out the {WINDOW:g} s window, with DPC replayed for {args.window:g} s.\n")
    print(f"| seed | config | rollout | DPC falls within {args.window:g} s | DPC's pelvis below {FALLEN_PELVIS_Z} m at (s) |")
    print("|---|---|---|---|---|")
    for seed, cid, r, _, _, long, drop in rows:
        print(f"| {seed} | {cid} | {r} | {'yes' if long else '**no**'} | {drop:.2f} |")
    late = sum(row[5] for row in rows)
    print(f"\n{len(rows)} such rollouts; DPC falls within {args.window:g} s in {late} of them.")


if __name__ == "__main__":
    main()
