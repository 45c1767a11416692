"""How smooth are a learned policy's actions on the benchmark? Mean |a_t − a_{t−1}| per tick, per joint.

LCP's purpose is smooth actions from the network that deploys; this measures them on the benchmark's own rollouts
(the paper's grids, the same seeded rollouts the benchmark runs), for one or more ONNX files side by side:

    python benchmarks/action_smoothness.py NAME=FILE.onnx [NAME=FILE.onnx ...] [--scenario all] [--rollouts 1]
        [--seed 3]

Per scenario: the mean over every controlled tick (from the takeover to the window's end) of the mean over the 29
joints of |a_t − a_{t−1}| (a in [−1, 1], the network's clipped output), with the first tick of each rollout
measured against a = 0 as the observation's a_{t−1} is. The tick count is printed so that two files compare on the
same ticks.
"""

from __future__ import annotations

import argparse
from collections import defaultdict

import numpy as np

from g1fall.bench import benchmark, controllers, scenarios
from g1fall.contract import NJ


def measure(files: dict[str, str], scenario_names: list[str], n_rollouts: int, seed: int) -> dict:
    """{name: {scenario: (mean |Δa|, ticks)}} on the paper's grids."""
    deltas: dict[int, list[float]] = defaultdict(list)
    previous: dict[int, np.ndarray] = {}
    original_act, original_reset = controllers.LearnedPolicy.act, controllers.LearnedPolicy.reset

    def act(self, world):
        command = original_act(self, world)
        a = self.action[:NJ].copy()
        deltas[id(self)].append(float(np.abs(a - previous.get(id(self), np.zeros(NJ))).mean()))
        previous[id(self)] = a
        return command

    def reset(self, world):
        previous.pop(id(self), None)
        return original_reset(self, world)

    controllers.LearnedPolicy.act, controllers.LearnedPolicy.reset = act, reset
    out: dict[str, dict[str, tuple[float, int]]] = {}
    try:
        world = benchmark.World()
        for name, path in files.items():
            spec = benchmark.AlgorithmSpec(name, policy=path, kind="learned")
            for scenario in scenario_names:
                deltas.clear()
                previous.clear()
                for cfg in scenarios.configs(scenario):
                    benchmark.run_config(cfg, [spec], n_rollouts, seed, world=world)
                values = [d for per in deltas.values() for d in per]
                out.setdefault(name, {})[scenario] = (float(np.mean(values)) if values else float("nan"), len(values))
    finally:
        controllers.LearnedPolicy.act, controllers.LearnedPolicy.reset = original_act, original_reset
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("policies", nargs="+", help="NAME=FILE.onnx")
    ap.add_argument("--scenario", default="all")
    ap.add_argument("--rollouts", type=int, default=1)
    ap.add_argument("--seed", type=int, default=3)
    args = ap.parse_args()
    bad = [p for p in args.policies if "=" not in p or not all(p.split("=", 1))]
    if bad:
        ap.exit(2, f"error: bad policy {bad[0]!r}; accepted: NAME=FILE.onnx\n")
    if args.scenario != "all" and args.scenario not in scenarios.SCENARIOS:
        ap.exit(2, f"error: bad --scenario {args.scenario!r}; accepted: all, {', '.join(scenarios.SCENARIOS)}\n")
    if args.rollouts < 1:
        ap.exit(2, f"error: bad --rollouts {args.rollouts}; accepted: an integer >= 1\n")
    files = dict(p.split("=", 1) for p in args.policies)
    names = list(scenarios.SCENARIOS) if args.scenario == "all" else [args.scenario]
    result = measure(files, names, args.rollouts, args.seed)
    print(f"mean |a_t - a_(t-1)| per tick and joint, {args.rollouts} rollout(s) per config, seed {args.seed}")
    print("| policy | " + " | ".join(names) + " |\n|---|" + "---|" * len(names))
    for name, per in result.items():
        print(f"| {name} | " + " | ".join(f"{per[s][0]:.4f} ({per[s][1]:,} ticks)" for s in names) + " |")


if __name__ == "__main__":
    main()
