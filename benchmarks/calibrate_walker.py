"""Measure the walker's achieved forward speed per command (``SPEED_CALIBRATION`` in g1fall/bench/scenarios.py).

Each command: 8 s from standing, speed = pelvis displacement over the last 6 s / 6 s, mean over seeds.

    python benchmarks/calibrate_walker.py [--walker fastsac] [--seeds 3] [--commands 0.15,0.5]
"""

from __future__ import annotations

import argparse

import numpy as np

from g1fall.bench.controllers import Walker
from g1fall.bench.rollout import tick
from g1fall.sim.robot import DEFAULT_POSE, World

COMMANDS = (0.15, 0.2, 0.22, 0.25, 0.45, 0.5, 0.55, 0.6, 0.9, 1.0)


def achieved_speed(world: World, walker: Walker, cmd: float, seed: int, seconds: float = 8.0) -> float:
    rng = np.random.default_rng(seed)
    world.reset(joint_pos=DEFAULT_POSE + rng.uniform(-0.05, 0.05, DEFAULT_POSE.size))
    walker.reset(world)
    walker.set_command(cmd)
    ticks = int(seconds / world.control_dt)
    start = None
    for k in range(ticks):
        if k == int(2.0 / world.control_dt):
            start = world.data.qpos[:2].copy()
        tick(world, walker)
    return float(np.linalg.norm(world.data.qpos[:2] - start) / (seconds - 2.0))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--walker", default="fastsac", choices=("fastsac", "ppo"))
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--commands", default=",".join(map(str, COMMANDS)),
                        help="forward commands, comma-separated (default: the calibration's)")
    args = parser.parse_args()
    try:
        commands = [float(c) for c in args.commands.split(",")]
    except ValueError:
        parser.exit(2, f"error: bad --commands {args.commands!r}; accepted: numbers in [-1, 1], e.g. 0.25,0.5\n")
    if args.seeds < 1 or not all(-1.0 <= c <= 1.0 for c in commands):
        parser.exit(2, f"error: bad --seeds {args.seeds} / --commands {args.commands!r}; accepted: seeds >= 1, "
                       "commands in [-1, 1]\n")
    world, walker = World(), Walker(args.walker)
    pairs = [(0.0, 0.0)]
    for cmd in commands:
        speeds = [achieved_speed(world, walker, cmd, s) for s in range(args.seeds)]
        pairs.append((cmd, round(float(np.mean(speeds)), 3)))
        print(f"command {cmd:4.2f}: {np.mean(speeds):.3f} ± {np.std(speeds):.3f} m/s")
    print("SPEED_CALIBRATION = (" + ", ".join(f"({c:g}, {s:g})" for c, s in pairs) + ")")


if __name__ == "__main__":
    main()
