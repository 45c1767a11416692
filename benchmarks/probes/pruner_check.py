# One-off probe. Finding: the tuning score at 100k steps does not rank the final scores (Spearman's rho +0.02 over 36 complete trials), so g1fall tune prunes nothing by default.
"""Does the tuning study's median pruner cut the right trials? Measured on a study's own recorded curves.

For the complete trials of a scalar study (every 100k-step evaluation on the tuning subset, then the score of
the exported policy) this prints:

- how well an early evaluation ranks the final scores (Spearman's rho of the value at each step against the
  final score): a pruner that acts at 100k steps is only as good as this rank correlation;
- the noise a score carries: the spread between consecutive evaluations of one trial from 200k steps on
  (one PPO update apart, the same rollouts) and the gap between the last evaluation and the final score,
  against the spread of the final scores between trials;
- pruning rules replayed on each complete trial against all the others (as if it had come last): Optuna's
  median rule (``MedianPruner(n_startup_trials=5, n_warmup_steps=1)``, the trial's best value so far
  against the median at each evaluation; ``g1fall tune``'s pruner until session 8), the same at the first
  evaluation only, the current value against the median at one step (300k or 400k: ``tune.MedianAt``, what
  ``prune_at`` sets), and successive halving (Optuna's ``SuccessiveHalvingPruner``, rungs at 100k·η^k
  steps, the best 1/η of every trial that reached a rung, pruned ones included, go on) for η = 2 and 3:
  which complete trials each would have cut, and how many of the three best;
- the cost: minutes per complete and per pruned trial, and the trials six hours buy with and without pruning.

It reads a copy of the study, so it can run beside the study it checks.

    python benchmarks/probes/pruner_check.py [--storage results/tune/reward-weights/study.db] [--study reward-weights]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import optuna

from g1fall.learn import tune

STARTUP, WARMUP = 5, 1  # the MedianPruner g1fall tune ran until session 8 (and MedianAt's n_startup_trials)


def ranks(x: np.ndarray) -> np.ndarray:
    return np.argsort(np.argsort(x)).astype(float)


def spearman(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.corrcoef(ranks(a), ranks(b))[0, 1])


def median_rule(curve: dict[int, float], others: list[dict[int, float]], first_only: bool) -> int | None:
    """The step at which the median rule prunes ``curve`` given other complete trials' curves (None: it runs).

    As Optuna's ``MedianPruner``: at a checked step, the trial's best value so far against the median of the
    others' values at that step."""
    if len(others) < STARTUP:
        return None
    checked = [step for step in sorted(curve) if step >= WARMUP]
    for step in checked[:1] if first_only else checked:
        values = [c[step] for c in others if step in c]
        best = min(v for s, v in curve.items() if s <= step)
        if values and best > float(np.median(values)):
            return step
    return None


def current_median_rule(curve: dict[int, float], others: list[dict[int, float]], at: int) -> int | None:
    """One check at step ``at``: the trial's current value against the median of the others' there (None: runs)."""
    values = [c[at] for c in others if at in c]
    if len(others) < STARTUP or at not in curve or not values:
        return None
    return at if curve[at] > float(np.median(values)) else None


def halving_rule(curve: dict[int, float], others: list[dict[int, float]], eta: int, first: int) -> int | None:
    """The rung at which successive halving prunes ``curve`` among ``others`` (None: it runs)."""
    rung = first
    while rung in curve:
        values = sorted([c[rung] for c in others if rung in c] + [curve[rung]])
        if curve[rung] > values[max(len(values) // eta - 1, 0)]:
            return rung
        rung *= eta
    return None


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--storage", default="results/tune/reward-weights/study.db", help="an SQLite study file")
    ap.add_argument("--study", default="reward-weights")
    args = ap.parse_args()
    trials = tune.read_trials(Path(args.storage), args.study)
    state = optuna.trial.TrialState
    complete = [t for t in trials if t.state == state.COMPLETE and t.intermediate_values]
    pruned = [t for t in trials if t.state == state.PRUNED]
    if len(complete) < 3:
        raise SystemExit(f"{args.storage}: {len(complete)} complete trials with curves; need 3 or more")
    final = np.array([t.value for t in complete])
    print(f"{len(complete)} complete and {len(pruned)} pruned trials; final score {final.min():.4f}–{final.max():.4f}, "
          f"sd {final.std(ddof=1):.4f} between trials")

    steps = sorted({s for t in complete for s in t.intermediate_values})
    print("\nrank correlation of the evaluation at a step with the final score (complete trials):")
    for step in steps:
        have = [t for t in complete if step in t.intermediate_values]
        if len(have) >= 3:
            rho = spearman(np.array([t.intermediate_values[step] for t in have]), np.array([t.value for t in have]))
            print(f"  {step:>9,} steps: rho {rho:+.2f} over {len(have)} trials")

    consecutive = [np.diff([t.intermediate_values[s] for s in sorted(t.intermediate_values) if s >= 200_000])
                   for t in complete]
    within = float(np.sqrt(np.mean(np.concatenate(consecutive) ** 2) / 2))
    last_gap = np.array([t.value - t.intermediate_values[max(t.intermediate_values)] for t in complete])
    print(f"\nnoise of one score: sd {within:.4f} between evaluations one PPO update apart (from 200k steps); "
          f"final minus last evaluation {last_gap.mean():+.4f} ± {last_gap.std(ddof=1):.4f}")
    print(f"  signal: the final scores' sd between trials is {final.std(ddof=1) / within:.1f}× that noise")

    order = sorted(complete, key=lambda t: t.number)
    best3 = {t.number for t in sorted(complete, key=lambda t: t.value)[:3]}
    first = steps[0]
    rules = {  # name: (curve, the other complete curves, every other curve) -> step pruned at, or None
        "median, every evaluation": lambda c, done, every: median_rule(c, done, first_only=False),
        "median, first evaluation": lambda c, done, every: median_rule(c, done, first_only=True),
        "current value, 300k": lambda c, done, every: current_median_rule(c, done, 300_000),
        "current value, 400k": lambda c, done, every: current_median_rule(c, done, 400_000),
        "halving, eta 2": lambda c, done, every: halving_rule(c, every, 2, first),
        "halving, eta 3": lambda c, done, every: halving_rule(c, every, 3, first),
    }
    print("\neach complete trial replayed under each rule against all the other trials (the step it is cut at):")
    print(f"  {'trial':>5}  {'final':>6}        " + "".join(f"{name:>26}" for name in rules))
    cut: dict[str, set[int]] = {name: set() for name in rules}
    for t in order:
        done = [o.intermediate_values for o in order if o is not t]
        every = done + [o.intermediate_values for o in pruned]
        cells = []
        for name, rule in rules.items():
            at = rule(t.intermediate_values, done, every)
            if at is not None:
                cut[name].add(t.number)
            cells.append(f"{at:,}" if at else "-")
        print(f"  {t.number:>5}  {t.value:.4f}{' (top 3)' if t.number in best3 else '':8}"
              + "".join(f"{c:>26}" for c in cells))
    for name in rules:
        print(f"  {name}: cuts {len(cut[name])} of {len(order)} complete trials, {len(best3 & cut[name])} of the top 3")

    minutes = {k: [(t.datetime_complete - t.datetime_start).total_seconds() / 60 for t in v if t.datetime_complete]
               for k, v in (("complete", complete), ("pruned", pruned))}
    full = float(np.mean(minutes["complete"]))
    if minutes["pruned"]:
        short = float(np.mean(minutes["pruned"]))
        share = len(pruned) / (len(pruned) + len(complete))
        mean = share * short + (1 - share) * full
        print(f"\ncost: {full:.1f} min per complete trial, {short:.1f} per pruned one; with {share:.0%} pruned, "
              f"{mean:.1f} min per trial: {360 / mean:.0f} trials in six hours against {360 / full:.0f} unpruned")


if __name__ == "__main__":
    main()
