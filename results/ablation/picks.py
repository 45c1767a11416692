"""Name the ablation's 12 picks (selection_rule.md) in results/ablation/picks.md once every run has reached the
budget, and not before: until then it lists what is missing and writes nothing (exit 1). A run is read from its
folder in logs/ablation/ where there is one, else from its committed snapshot (results/ablation/snapshot/).

    python results/ablation/picks.py [--root .]
"""

from __future__ import annotations

import argparse
import csv
import sys
from pathlib import Path

import yaml

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
from pick import pick  # noqa: E402  results/pick.py: the rule for one run

BUDGET = 5_000_000
FIRST = 2_500_000  # the curriculum reaches p = 1 at half of the 5M budget (progress_fraction 0.5)
SEEDS = (0, 1)


def run_folders(root: Path, variant: str, seed: int) -> tuple[Path | None, Path | None]:
    """(the run folder in logs/ if it exists, the committed snapshot if it exists)."""
    run = root / "logs" / "ablation" / variant / f"seed{seed}" / "ppo" / "G1Fall-v0_1"
    snap = root / "results" / "ablation" / "snapshot" / f"{variant}_seed{seed}"
    return (run if run.is_dir() else None), (snap if snap.is_dir() else None)


def last_evaluated(folder: Path) -> int:
    try:
        with open(folder / "eval.csv", newline="") as f:
            return max((int(float(r["timesteps"])) for r in csv.DictReader(f)), default=0)
    except OSError:
        return 0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--root", type=Path, default=Path(__file__).resolve().parent.parent.parent)
    args = ap.parse_args()
    variants = list(yaml.safe_load((args.root / "results" / "ablation" / "variants.yml").read_text()))
    rows, missing = [], []
    for variant in variants:
        for seed in SEEDS:
            run, snap = run_folders(args.root, variant, seed)
            source = run or snap
            done = last_evaluated(source) if source else 0
            if done < BUDGET:
                missing.append(f"{variant} seed {seed} ({done:,} of {BUDGET:,} steps evaluated)")
                continue
            step = pick(source, FIRST, snap)
            if step is None:
                missing.append(f"{variant} seed {seed} (no candidate with a model)")
                continue
            with open(source / "eval.csv", newline="") as f:
                score = next(float(r["score_vs_scripted"]) for r in csv.DictReader(f) if int(float(r["timesteps"])) == step)
            rows.append((variant, seed, step, score))
    if missing:
        print("not all 12 runs are done; picks.md not written. Missing: " + "; ".join(missing), file=sys.stderr)
        return 1
    lines = ["# The ablation's picks (`results/ablation/picks.py`, by `selection_rule.md`)", "",
             "| variant | training seed | pick (env steps) | score_vs_scripted |", "|---|---|---|---|"]
    lines += [f"| {v} | {s} | {step:,} | {score:.4f} |" for v, s, step, score in rows]
    (args.root / "results" / "ablation" / "picks.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
