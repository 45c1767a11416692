"""The hardest-falls screen's table (results/hardest/selection_rule.md): per hard cell each algorithm's mean contact
force and motion energy, each candidate's ratios to the lower of DPC's and the crouch's, its hard score (the worst
ratio) and the pick.

    python results/hardest/score.py logs/hardest/seed51 [--out results/hardest/screen_seed51]

writes OUT.md and OUT.csv (one row per hard cell and algorithm).
"""

from __future__ import annotations

import argparse
import csv
import sys
from pathlib import Path

from g1fall.bench.cells import HARDEST_FALL_RATE, view

SCRIPTED = ("baseline", "dpc", "crouch")
METRICS = ("contact_force", "motion_energy")
EXTRA = ("critical_contact_force", "hands_first_rate")


def load(folder: Path) -> list[dict]:
    rows = []
    for f in sorted(folder.glob("*/configs.csv")):
        with open(f, newline="") as fh:
            rows += list(csv.DictReader(fh))
    if not rows:
        sys.exit(f"error: no */configs.csv under '{folder}'")
    return rows


def extras(rows: list[dict]) -> dict[tuple, dict[str, float]]:
    """Per (scenario, body, force, algorithm): the mean over the cell's configs of the columns the cell view
    leaves out (pelvis + torso contact force; the share of falls landing hands first)."""
    acc: dict[tuple, dict[str, list[float]]] = {}
    for r in rows:
        key = (r["scenario"], r["body"], f"{float(r['force']):g}", r["algorithm"])
        for c in EXTRA:
            if r.get(c) not in (None, "", "nan"):
                acc.setdefault(key, {}).setdefault(c, []).append(float(r[c]))
    return {k: {c: sum(v) / len(v) for c, v in d.items()} for k, d in acc.items()}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("folder", type=Path)
    ap.add_argument("--out", type=Path)
    args = ap.parse_args()
    seed = args.folder.name.removeprefix("seed")
    out = args.out or Path(f"results/hardest/screen_seed{seed}")
    rows = load(args.folder)
    cells = view(rows, "cells", reference=None)
    extra = extras(rows)
    algorithms = list(dict.fromkeys(e["algorithm"] for e in cells))
    candidates = [a for a in algorithms if a not in SCRIPTED]
    by_cell: dict[tuple, dict[str, dict]] = {}
    for e in cells:
        by_cell.setdefault((e["scenario"], e["body"], e["force"]), {})[e["algorithm"]] = e
    hard = {k: v for k, v in by_cell.items() if v["baseline"]["baseline_fall_rate"] >= HARDEST_FALL_RATE}
    soft = [k for k in by_cell if k not in hard]

    table = []
    score = {c: 0.0 for c in candidates}
    worst_at = {c: "" for c in candidates}
    for key, per in hard.items():
        bar = {m: min(per["dpc"][m], per["crouch"][m]) for m in METRICS}
        for a in algorithms:
            e = per[a]
            row = {"scenario": key[0], "body": key[1], "force": key[2], "algorithm": a,
                   "baseline_fall_rate": f"{e['baseline_fall_rate']:.3f}", "n_configs": e["n_configs"],
                   **{m: f"{e[m]:.4g}" for m in METRICS},
                   **{c: f"{extra.get((*key, a), {}).get(c, float('nan')):.4g}" for c in EXTRA}}
            for m in METRICS:
                r = e[m] / bar[m]
                row[f"{m}_ratio"] = f"{r:.4f}"
                if a in score and r > score[a]:
                    score[a], worst_at[a] = r, f"{key[0]} {key[1]} {key[2]} N {m.replace('_', ' ')}"
            table.append(row)
    with open(out.with_suffix(".csv"), "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(table[0]))
        w.writeheader()
        w.writerows(table)

    ranked = sorted(candidates, key=lambda c: (score[c], c != "shipped"))
    pick = ranked[0]
    lines = [f"# Hardest-falls screen, seed {seed} (`results/hardest/score.py {args.folder}`)", "",
             f"Hard cells (Baseline falls ≥ {HARDEST_FALL_RATE:.0%}): "
             + "; ".join(f"{s} {b} {f} N ({hard[(s, b, f)]['baseline']['baseline_fall_rate']:.0%})" for s, b, f in hard)
             + ". Not hard: " + ("; ".join(f"{s} {b} {f} N ({by_cell[(s, b, f)]['baseline']['baseline_fall_rate']:.0%})"
                                             for s, b, f in soft) or "none") + ".", "",
             "Hard score = the worst ratio over the hard cells and both metrics of the candidate to the lower of DPC "
             "and the crouch (< 1: below both everywhere).", "",
             "| candidate | hard score | worst cell | " + " | ".join(
                 f"{s} {b} {f} CF / E" for s, b, f in hard) + " |",
             "|---|---|---|" + "---|" * len(hard)]
    for c in ranked:
        cellr = []
        for per in hard.values():
            bar = {m: min(per["dpc"][m], per["crouch"][m]) for m in METRICS}
            cellr.append(" / ".join(f"{per[c][m] / bar[m]:.3f}" for m in METRICS))
        lines.append(f"| {c} | {score[c]:.3f} | {worst_at[c]} | " + " | ".join(cellr) + " |")
    lines += ["", "The best any candidate reaches per hard cell (its ratio to the lower of DPC and the crouch; which "
              "candidate): a cell-metric whose best ratio is above 1 is won by no network screened here.", "",
              "| cell | best contact force ratio | best motion energy ratio | best of both (the larger ratio) |",
              "|---|---|---|---|"]
    for (s, b, f), per in hard.items():
        bar = {m: min(per["dpc"][m], per["crouch"][m]) for m in METRICS}
        ratio = {c: {m: per[c][m] / bar[m] for m in METRICS} for c in candidates}
        best = [min(candidates, key=lambda c, m=m: ratio[c][m]) for m in METRICS]
        both = min(candidates, key=lambda c: max(ratio[c].values()))
        lines.append(f"| {s} {b} {f} N | " + " | ".join(f"{ratio[c][m]:.3f} ({c})" for c, m in zip(best, METRICS))
                     + f" | {max(ratio[both].values()):.3f} ({both}) |")
    lines += ["", "Means per hard cell (contact force N / motion energy J; pelvis + torso contact force N; "
              "share of falls landing hands first):", "",
              "| cell | algorithm | CF | E | pelvis + torso CF | hands first |", "|---|---|---|---|---|---|"]
    for row in table:
        lines.append(f"| {row['scenario']} {row['body']} {row['force']} N | {row['algorithm']} | "
                     f"{row['contact_force']} | {row['motion_energy']} | {row['critical_contact_force']} | "
                     f"{row['hands_first_rate']} |")
    lines += ["", f"**Pick by the rule: {pick}** (hard score {score[pick]:.3f}; shipped {score['shipped']:.3f})."
              if "shipped" in score else f"**Lowest hard score: {pick}** ({score[pick]:.3f})."]
    out.with_suffix(".md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
