"""Which bodies carry the motion-energy metric? The per-body upper mean (top 5 % of rollouts × time, in J) of each
algorithm on a few push configs, sorted by ours'.

The benchmark's motion energy is the mean over the 30 bodies of each body's upper mean, so a light arm link that
swings fast for a tenth of a second counts as much as the torso's fall; the reward's ``motion_energy`` term sums
½ m ‖v‖² per step and so weighs that swing by its short duration (``motion_energy_peak`` is the term that follows
the metric). Off the README's seeds and grids (default seed 11).

    python benchmarks/energy_per_body.py [--policy ours.onnx] [--configs 5] [--rollouts 2] [--seed 11]
"""

from __future__ import annotations

import argparse

import numpy as np

from g1fall.bench.benchmark import parse_algorithms, run_config
from g1fall.bench.scenarios import configs
from g1fall.sim.robot import World

ALGORITHMS = ("baseline", "crouch", "dpc", "ours")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--policy", default="", help="ours' ONNX file (default: the shipped policy)")
    ap.add_argument("--configs", type=int, default=5, help="configs per push scenario, spread over its grid")
    ap.add_argument("--rollouts", type=int, default=2)
    ap.add_argument("--seed", type=int, default=11)
    args = ap.parse_args()
    if args.configs < 1 or args.rollouts < 1:
        ap.error(f"bad --configs {args.configs} / --rollouts {args.rollouts}; accepted: integers >= 1")
    world = World()
    names = [world.model.body(i).name for i in range(1, world.model.nbody)]
    specs = parse_algorithms(list(ALGORITHMS), args.policy)
    chosen = []
    for scenario in ("stance-push", "walk-push"):
        grid = configs(scenario)
        chosen += [grid[i] for i in np.linspace(0, len(grid) - 1, args.configs).round().astype(int)]
    per_body: dict[str, list[np.ndarray]] = {a.label: [] for a in specs}
    for cfg in chosen:
        result = run_config(cfg, specs, args.rollouts, args.seed, world)
        for label in per_body:
            per_body[label].append(result[label]["motion_energy"])
    mean = {label: np.mean(v, axis=0) for label, v in per_body.items()}
    print(f"`python benchmarks/energy_per_body.py{' --policy ' + args.policy if args.policy else ''}`: ours = "
          f"{args.policy or 'the shipped policy'}; {len(chosen)} configs ({args.configs} stance-push, {args.configs} "
          f"walk-push) × {args.rollouts} rollouts, seed {args.seed}; per-body upper mean (J), mean over configs\n")
    print("| body | mass (kg) | " + " | ".join(mean) + " |")
    print("|---|---|" + "---|" * len(mean))
    print("| **mean over bodies (the metric)** | | " + " | ".join(f"**{v.mean():.2f}**" for v in mean.values()) + " |")
    for i in np.argsort(-mean["ours"]):
        print(f"| {names[i]} | {world.body_mass[i]:.2f} | " + " | ".join(f"{v[i]:.2f}" for v in mean.values()) + " |")


if __name__ == "__main__":
    main()
