# One-off probe. Finding: run 2's policy had the lowest torso energy but arm links peaking at 2-3x the crouch's, which led to the per-body peak reward term of run 10; at 750 N the shipped policy lands on hands and feet and spares torso, shoulders and hips (results/training/run10/, run12/).
"""Which bodies carry a metric? The per-body upper mean (top 5 % of rollouts × time) of each algorithm on a few push
configs, sorted by ours', and its sum over groups of links (wrists, shoulders, hips, ...).

The benchmark's motion energy and contact force are means over the 30 bodies of each body's upper mean, so a light
arm link that swings fast for a tenth of a second counts as much as the torso's fall; the reward's ``motion_energy``
term sums ½ m ‖v‖² per step and so weighs that swing by its short duration (``motion_energy_peak`` is the term that
follows the metric). ``--metric contact_force`` shows where each algorithm lands (hands, shoulders, hips, ...);
``--force`` keeps the configs of one push magnitude. Off the README's seeds (default seed 11).

    python benchmarks/probes/energy_per_body.py [--policy ours.onnx] [--configs 5] [--rollouts 2] [--seed 11]
        [--metric motion_energy|contact_force] [--force 750]
"""

from __future__ import annotations

import argparse

import numpy as np

from g1fall.bench.benchmark import parse_algorithms, run_config
from g1fall.bench.scenarios import configs
from g1fall.sim.robot import World

ALGORITHMS = ("baseline", "crouch", "dpc", "ours")
UNITS = {"motion_energy": "J", "contact_force": "N"}
GROUPS = ("wrist", "elbow", "shoulder", "torso", "waist", "pelvis", "hip", "knee", "ankle")


def group_of(body: str) -> str:
    """The group of a G1 link by its name (``left_wrist_pitch_link`` → ``wrist``; the head is on torso_link)."""
    return next((g for g in GROUPS if g in body), body)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--policy", default="", help="ours' ONNX file (default: the shipped policy)")
    ap.add_argument("--configs", type=int, default=5, help="configs per push scenario, spread over its grid")
    ap.add_argument("--rollouts", type=int, default=2)
    ap.add_argument("--seed", type=int, default=11)
    ap.add_argument("--metric", default="motion_energy", choices=sorted(UNITS))
    ap.add_argument("--force", type=float, default=None, help="only the configs of this push magnitude (N)")
    args = ap.parse_args()
    if args.configs < 1 or args.rollouts < 1:
        ap.error(f"bad --configs {args.configs} / --rollouts {args.rollouts}; accepted: integers >= 1")
    world = World()
    names = [world.model.body(i).name for i in range(1, world.model.nbody)]
    specs = parse_algorithms(list(ALGORITHMS), args.policy)
    chosen = []
    for scenario in ("stance-push", "walk-push"):  # a scenario without configs of --force adds none
        grid = [c for c in configs(scenario) if args.force is None or c.force == args.force]
        if grid:
            chosen += [grid[i] for i in np.linspace(0, len(grid) - 1, min(args.configs, len(grid))).round().astype(int)]
    if not chosen:
        forces = sorted({c.force for sc in ("stance-push", "walk-push") for c in configs(sc)})
        ap.error(f"bad --force {args.force:g}: no push config has it; accepted: {', '.join(f'{f:g}' for f in forces)}")
    per_body: dict[str, list[np.ndarray]] = {a.label: [] for a in specs}
    for cfg in chosen:
        result = run_config(cfg, specs, args.rollouts, args.seed, world)
        for label in per_body:
            per_body[label].append(result[label][args.metric])
    mean = {label: np.mean(v, axis=0) for label, v in per_body.items()}
    unit = UNITS[args.metric]
    command = ["python benchmarks/probes/energy_per_body.py"]
    if args.policy:
        command.append(f"--policy {args.policy}")
    if args.metric != "motion_energy":
        command.append(f"--metric {args.metric}")
    if args.force is not None:
        command.append(f"--force {args.force:g}")
    command = " ".join(command)
    n_stance = sum(c.scenario == "stance-push" for c in chosen)
    print(f"`{command}`: ours = {args.policy or 'the shipped policy'}; {len(chosen)} configs ({n_stance} stance-push, "
          f"{len(chosen) - n_stance} walk-push{'' if args.force is None else f', {args.force:g} N'}) × {args.rollouts} "
          f"rollouts, seed {args.seed}; per-body upper mean of {args.metric} ({unit}), mean over configs\n")
    print("| body | mass (kg) | " + " | ".join(mean) + " |")
    print("|---|---|" + "---|" * len(mean))
    print("| **mean over bodies (the metric)** | | " + " | ".join(f"**{v.mean():.2f}**" for v in mean.values()) + " |")
    for i in np.argsort(-mean["ours"]):
        print(f"| {names[i]} | {world.body_mass[i]:.2f} | " + " | ".join(f"{v[i]:.2f}" for v in mean.values()) + " |")
    members: dict[str, list[int]] = {}
    for i, name in enumerate(names):
        members.setdefault(group_of(name), []).append(i)
    print(f"\nSummed over each group's links ({unit}):\n")
    print("| group | links | " + " | ".join(mean) + " |")
    print("|---|---|" + "---|" * len(mean))
    for g, idx in sorted(members.items(), key=lambda item: -mean["ours"][item[1]].sum()):
        print(f"| {g} | {len(idx)} | " + " | ".join(f"{v[idx].sum():.1f}" for v in mean.values()) + " |")


if __name__ == "__main__":
    main()
