"""Condition 2 of results/hardest/selection_rule.md: on each keep folder's summary.json, the pick's contact force and
motion energy margins below every other default algorithm (the shipped ``ours`` is the one the pick would replace,
so it is shown beside them, not counted).

    python results/hardest/margins.py logs/hardest/keep52 [--out results/hardest/keep_seed52.md]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

OTHERS = ("baseline", "ztc", "dpc", "crouch", "ours-a0")
TARGETS = {"contact_force": 0.10, "motion_energy": 0.05}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("folder", type=Path)
    ap.add_argument("--out", type=Path)
    args = ap.parse_args()
    seed = args.folder.name.removeprefix("keep")
    out = args.out or Path(f"results/hardest/keep_seed{seed}.md")
    lines = [f"# Condition 2 at seed {seed}: the pick's margins on the off-grid generalisation grids "
             f"(`results/hardest/margins.py {args.folder}`)", "",
             "| grid | metric | pick | shipped ours | best other default (value) | margin | target | holds |",
             "|---|---|---|---|---|---|---|---|"]
    holds_all = True
    for sub in sorted(p for p in args.folder.iterdir() if (p / "summary.json").is_file()):
        summary = json.loads((sub / "summary.json").read_text())
        for scenario, algs in summary.items():
            for m, target in TARGETS.items():
                best = min(OTHERS, key=lambda a: algs[a][m])
                margin = 1 - algs["pick"][m] / algs[best][m]
                ok = margin >= target
                holds_all &= ok
                lines.append(f"| {sub.name} ({scenario}) | {m.replace('_', ' ')} | {algs['pick'][m]:.3f} | "
                             f"{algs['ours'][m]:.3f} | {best} ({algs[best][m]:.3f}) | {margin:.1%} | "
                             f"{target:.0%} | {'yes' if ok else 'no'} |")
    lines += ["", f"**Condition 2 {'holds' if holds_all else 'fails'}.**"]
    out.write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
