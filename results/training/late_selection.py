"""A late-takeover fine-tune of the shipped policy (run 4, run 5) against the shipped policy, as deployed.

Every checkpoint was scored by ``benchmarks/select_checkpoints.py RUN --steps N --seeds 3,4 --workers 2
--trigger detector`` (all 162 configs, 1 rollout; the shipped policy once, beside one of the checkpoints): each
algorithm takes over when the fall detector fires, and the ratio is ours@det / the better of dpc@det and
crouch@det on the same rollouts (< 1: ours lower). Rollouts in which the detector never fires are the walker's
for every algorithm, so they pull every ratio towards 1. Reads the run folder's ``selection_det_*.json`` and
writes its ``selection.md``.

    python results/training/late_selection.py results/training/run4
"""

from __future__ import annotations

import json
import re
import sys
from pathlib import Path

COLUMNS = ("stance-push CF", "stance-push E", "walk-push CF", "walk-push E", "walk-break CF", "walk-break E", "worst")


def candidates(folder: Path, run: str) -> dict[str, dict[str, dict[str, float]]]:
    """{label: {seed: ratios}}: the shipped policy first, then the run's checkpoints by step."""
    found: dict[str, dict] = {}
    steps: dict[str, int] = {}
    for path in sorted(folder.glob("selection_det_*.json")):
        for key, per_seed in json.loads(path.read_text()).items():
            if m := re.fullmatch(r"G1Fall-v0_\d+_(\d+)", key):
                label = f"{run}, {int(m.group(1)) / 1e6:.1f}M"
                steps[label] = int(m.group(1))
            else:  # another candidate: the shipped policy (run 2's best, 14.1M) or an exported checkpoint
                label = "shipped (run 2, 14.1M)" if key == "shipped" else key
                steps[label] = 0 if key == "shipped" else 1
            found[label] = per_seed
    return {k: found[k] for k in sorted(found, key=steps.get)}


def main() -> None:
    if len(sys.argv) != 2 or not Path(sys.argv[1]).is_dir():
        sys.exit(f"usage: python {sys.argv[0]} RESULTS_FOLDER (e.g. results/training/run4)")
    folder = Path(sys.argv[1])
    run = folder.name.replace("run", "run ")
    lines = ["| candidate | seed | " + " | ".join(COLUMNS) + " |", "|---|---|" + "---|" * len(COLUMNS)]
    for label, per_seed in candidates(folder, run).items():
        for seed, r in per_seed.items():
            lines.append(f"| {label} | {seed} | " + " | ".join(f"{r[c]:.3f}" for c in COLUMNS) + " |")
    text = (f"# {run.capitalize()} against the shipped policy under the fall detector (seeds 3 and 4)\n\n"
            f"Written by `python results/training/late_selection.py {sys.argv[1]}` from the committed selection files; "
            "ratio = ours@det / the better of dpc@det and crouch@det.\n\n" + "\n".join(lines) + "\n")
    (folder / "selection.md").write_text(text)
    print(text)


if __name__ == "__main__":
    main()
