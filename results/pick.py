"""The selection rule of the long runs (results/paper_method/, results/ladder/crouch/ and results/ablation/: each
run's selection_rule.md), written once: the candidates are the run's checkpoints at a step >= FIRST (the first at
p = 1) that have a model (in the run's checkpoints/, or exported into its snapshot folder as candidate_<step>.onnx
after the checkpoint itself was left behind); the pick is the candidate with the lowest ``score_vs_scripted`` in the
run's eval.csv, a tie going to the later step. Applied step by step (keep the lowest so far) it gives the pick of
the rule applied once at the end, which is why a snapshot need keep only the leader. Prints the step, or nothing
while no candidate has been evaluated yet; --table prints the candidates as Markdown with the pick marked.

    .venv/bin/python results/pick.py RUN --first 2500000 [--also SNAPSHOT_DIR] [--table]
"""

from __future__ import annotations

import argparse
import csv
import re
import sys
from pathlib import Path


def steps_with_model(run: Path, snapshot: Path | None) -> set[int]:
    """Steps of the run's checkpoints, and of the candidates an earlier snapshot exported (their checkpoints gone)."""
    have = {int(m.group(1)) for p in (run / "checkpoints").glob("model_*_steps.zip")
            if (m := re.fullmatch(r"model_(\d+)_steps\.zip", p.name))}
    if snapshot is not None:
        have |= {int(m.group(1)) for p in snapshot.glob("candidate_*.onnx")
                 if (m := re.fullmatch(r"candidate_(\d+)\.onnx", p.name))}
    return have


def candidates(run: Path, first: int, snapshot: Path | None = None) -> list[dict]:
    """eval.csv's rows of the candidates, in step order (``timesteps`` as int, ``score_vs_scripted`` as float)."""
    have = steps_with_model(run, snapshot)
    with open(run / "eval.csv", newline="") as f:
        rows = [{**r, "timesteps": int(float(r["timesteps"])), "score_vs_scripted": float(r["score_vs_scripted"])}
                for r in csv.DictReader(f)]
    return [r for r in rows if r["timesteps"] >= first and r["timesteps"] in have]


def _lowest(rows: list[dict]) -> int | None:
    best: dict | None = None
    for row in rows:
        if best is None or row["score_vs_scripted"] <= best["score_vs_scripted"]:  # <=: a tie goes to the later
            best = row
    return best["timesteps"] if best else None


def pick(run: Path, first: int, snapshot: Path | None = None) -> int | None:
    return _lowest(candidates(run, first, snapshot))


def table(run: Path, first: int, snapshot: Path | None = None) -> str:
    rows = candidates(run, first, snapshot)
    chosen = _lowest(rows)
    metrics = [("contact_force", "contact force (N)", "{:.1f}"), ("motion_energy", "motion energy (J)", "{:.3f}"),
               ("actuation_impulse", "actuation impulse (rad/s)", "{:.4f}"), ("fall_rate", "fall rate", "{:.0%}")]
    lines = ["| step | score_vs_scripted | " + " | ".join(name for _, name, _ in metrics) + " |",
             "|---|---|" + "---|" * len(metrics)]
    for r in rows:
        mark = " **(pick)**" if r["timesteps"] == chosen else ""
        values = [fmt.format(float(r[key])) if r.get(key) not in (None, "") else "" for key, _, fmt in metrics]
        lines.append(f"| {r['timesteps']:,}{mark} | {r['score_vs_scripted']:.4f} | " + " | ".join(values) + " |")
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run", type=Path)
    ap.add_argument("--first", type=int, required=True, help="the first candidate step (the run's first at p = 1)")
    ap.add_argument("--also", type=Path, default=None, help="a snapshot folder whose candidate_<step>.onnx count too")
    ap.add_argument("--table", action="store_true", help="print the candidates as a Markdown table")
    args = ap.parse_args()
    if not (args.run / "eval.csv").is_file():
        print(f"bad run '{args.run}': no eval.csv; accepted: a run folder of g1fall train", file=sys.stderr)
        sys.exit(2)
    if args.table:
        print(table(args.run, args.first, args.also))
    else:
        step = pick(args.run, args.first, args.also)
        print("" if step is None else step)


if __name__ == "__main__":
    main()
