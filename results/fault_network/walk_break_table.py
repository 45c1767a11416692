"""Walk-break ratios of learned candidates against the default algorithms, per seed folder.

    .venv/bin/python results/fault_network/walk_break_table.py results/training/run37/screen/seed3 results/training/run37/screen/seed4

Each folder is a ``g1fall evaluate --scenario walk-break`` run holding the default algorithms (Baseline, ZTC, DPC,
crouch, ``ours``, ``ours-a0``) and any number of candidates. A learned entry's ratio is its value / the lowest of the
default rivals' (``ours`` and every candidate left out, ``ours-a0`` in: the crouch behind the same gate); worst = the
larger of the contact-force and motion-energy ratios. Prints one row per learned entry, the worse seed last.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

RIVALS = ("baseline", "ztc", "dpc", "crouch", "ours-a0")
METRICS = ("contact_force", "motion_energy")


def ratios(summary: dict) -> dict[str, dict[str, float]]:
    """entry → {metric: ratio, "worst": the larger one} for every learned entry of a walk-break summary."""
    wb = summary["walk-break"]
    best = {m: min(wb[a][m] for a in RIVALS if a in wb) for m in METRICS}
    out = {}
    for name, v in wb.items():
        if name in RIVALS or name.endswith("-a0"):
            continue
        r = {m: v[m] / best[m] for m in METRICS}
        out[name] = {**r, "worst": max(r.values())}
    return out


def main(folders: list[Path]) -> None:
    per = [ratios(json.loads((f / "summary.json").read_text())) for f in folders]
    names = sorted(per[0], key=lambda n: (n != "ours", n))
    print("| candidate | " + " | ".join(f"CF / E / worst at {f.name}" for f in folders) + " | worst at the worse seed |")
    print("|---|" + "---|" * (len(folders) + 1))
    for n in names:
        cells = [f"{p[n]['contact_force']:.3f} / {p[n]['motion_energy']:.3f} / {p[n]['worst']:.3f}" for p in per]
        print(f"| {n} | " + " | ".join(cells) + f" | {max(p[n]['worst'] for p in per):.3f} |")


if __name__ == "__main__":
    if len(sys.argv) < 2:
        sys.exit("usage: walk_break_table.py FOLDER [FOLDER ...]")
    main([Path(a) for a in sys.argv[1:]])
