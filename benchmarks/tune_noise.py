"""How noisy is the tuning objective? One policy scored on the tuning subset at several subset seeds.

Each seed gives other rollouts of the same 15 configs (the scripted reference is recomputed on them), so the
spread is the evaluation noise a trial's score carries before any training noise. It decided that actuation
impulse enters the scalar score on its log (README, "Tuning").

    python benchmarks/tune_noise.py [--policy FILE.onnx] [--seeds 777,778,779,780]
"""

from __future__ import annotations

import argparse
import dataclasses
import math

import numpy as np

from g1fall.bench import benchmark
from g1fall.learn import tune


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--policy", default="", help="an .onnx file (default: the shipped policy)")
    ap.add_argument("--seeds", default="777,778,779,780")
    args = ap.parse_args()
    space = tune.load_space()
    rows = []
    for seed in (int(s) for s in args.seeds.split(",")):
        s = dataclasses.replace(space, seed=seed)
        reference = benchmark.scripted_reference(tune.tune_subset(s), s.eval_rollouts, seed)
        n = tune.normalise(tune.subset_metrics(args.policy, "ours", s), reference)
        rows.append((seed, n, tune.scalar_score(n)))
        print(f"seed {seed}: CF {n['contact_force']:.4f}  E {n['motion_energy']:.4f}  AI {n['actuation_impulse']:.3f}"
              f"  score {rows[-1][2]:.4f}", flush=True)
    cfe = np.array([(n["contact_force"] + n["motion_energy"]) / 2 for _, n, _ in rows])
    ai = np.array([n["actuation_impulse"] for _, n, _ in rows])
    score = np.array([sc for _, _, sc in rows])
    print(f"sd over {len(rows)} seeds: mean(CF, E) {cfe.std(ddof=1):.4f}, {tune.AI_WEIGHT}·AI {tune.AI_WEIGHT * ai.std(ddof=1):.4f}, "
          f"{tune.AI_WEIGHT}·ln(AI) {tune.AI_WEIGHT * np.std([math.log(a) for a in ai], ddof=1):.4f}, score {score.std(ddof=1):.4f}")


if __name__ == "__main__":
    main()
