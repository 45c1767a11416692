"""Measure the walker's achieved forward speed per command (``SPEED_CALIBRATION`` in g1fall/bench/scenarios.py).

Each command: 8 s from standing, speed = pelvis displacement over the last 6 s / 6 s, mean over seeds.

    python benchmarks/calibrate_walker.py [--walker fastsac] [--seeds 3]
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
    args = parser.parse_args()
    world, walker = World(), Walker(args.walker)
    pairs = [(0.0, 0.0)]
    for cmd in COMMANDS:
        speeds = [achieved_speed(world, walker, cmd, s) for s in range(args.seeds)]
        pairs.append((cmd, round(float(np.mean(speeds)), 3)))
        print(f"command {cmd:4.2f}: {np.mean(speeds):.3f} ± {np.std(speeds):.3f} m/s")
    print("SPEED_CALIBRATION = (" + ", ".join(f"({c:g}, {s:g})" for c, s in pairs) + ")")


if __name__ == "__main__":
    main()
