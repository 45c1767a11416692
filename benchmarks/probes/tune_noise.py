# One-off probe. Finding: a linear actuation-impulse term carried most of the tuning score's seed noise (sd 0.039 against 0.011 for mean(CF, E)), so the score takes AI on its log; rescoring moved the study's best trial from first to fifth.
"""How noisy is the tuning objective? Policies scored on the tuning subset at several subset seeds.

Each seed gives other rollouts of the same 15 configs (the scripted reference is recomputed on them), so the
spread is the evaluation noise a trial's score carries before any training noise. It decided that actuation
impulse enters the scalar score on its log (README, "Tuning"). With ``--study``, the best complete trials of
a study are rescored the same way (each trial's exported ``policy.onnx``, kept in its run folder): does the
study's order hold at seeds it did not use?

    python benchmarks/probes/tune_noise.py [--policy FILE.onnx] [--seeds 777,778,779,780]
    python benchmarks/probes/tune_noise.py --study results/tune/reward-weights/study.db --top 5 --seeds 778,779,780
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np

from g1fall.learn import tune


def scores(policy: str, space: tune.Space, seeds: list[int], references: dict[str, dict]) -> list[tuple[int, dict, float]]:
    """[(seed, metrics relative to the best scripted controller, scalar score)] of one policy."""
    return [(seed, *tune.score_at(policy, space, seed, references)) for seed in seeds]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--policy", default="", help="an .onnx file (default: the shipped policy)")
    ap.add_argument("--seeds", default="777,778,779,780")
    ap.add_argument("--study", default="", help="an SQLite study file: rescore its best complete trials")
    ap.add_argument("--study-name", default="reward-weights")
    ap.add_argument("--top", type=int, default=5, help="with --study: how many of its best trials")
    args = ap.parse_args()
    space = tune.load_space()
    seeds = [int(s) for s in args.seeds.split(",")]
    references: dict[str, dict] = {}
    if args.study:
        print(f"{'trial':>5} {'study score':>11} " + " ".join(f"{'seed ' + str(s):>9}" for s in seeds)
              + f" {'mean':>7} {'sd':>7}")
        for t in tune.top_complete(tune.read_trials(Path(args.study), args.study_name), args.top):
            policy = Path(t.user_attrs["run_dir"]) / "policy.onnx"
            if not policy.is_file():
                print(f"{t.number:>5} {t.value:11.4f} (no {policy})")
                continue
            sc = np.array([score for _, _, score in scores(str(policy), space, seeds, references)])
            print(f"{t.number:>5} {t.value:11.4f} " + " ".join(f"{v:9.4f}" for v in sc)
                  + f" {sc.mean():7.4f} {sc.std(ddof=1) if len(sc) > 1 else 0:7.4f}", flush=True)
        return
    rows = scores(args.policy, space, seeds, references)
    for seed, n, score in rows:
        print(f"seed {seed}: CF {n['contact_force']:.4f}  E {n['motion_energy']:.4f}  AI {n['actuation_impulse']:.3f}"
              f"  score {score:.4f}", flush=True)
    cfe = np.array([(n["contact_force"] + n["motion_energy"]) / 2 for _, n, _ in rows])
    ai = np.array([n["actuation_impulse"] for _, n, _ in rows])
    score = np.array([sc for _, _, sc in rows])
    print(f"sd over {len(rows)} seeds: mean(CF, E) {cfe.std(ddof=1):.4f}, {tune.AI_WEIGHT}·AI {tune.AI_WEIGHT * ai.std(ddof=1):.4f}, "
          f"{tune.AI_WEIGHT}·ln(AI) {tune.AI_WEIGHT * np.std([math.log(a) for a in ai], ddof=1):.4f}, score {score.std(ddof=1):.4f}")


if __name__ == "__main__":
    main()
