"""Run 3 against run 2 at (about) equal steps on the held-out selection grids, from the committed selection files.

Both runs' checkpoints were scored by ``benchmarks/select_checkpoints.py`` on all 162 configs, 1 rollout, seeds
3 and 4 (never the README's seeds), as ours / the better of DPC and the crouch on the same rollouts (< 1: ours
lower); the scripted rollouts are the same in every run, so the rows compare. Writes ``selection.md`` here.

    python results/training/run3/selection.py
"""

from __future__ import annotations

import json
from pathlib import Path

HERE = Path(__file__).resolve().parent
COLUMNS = ("stance-push CF", "stance-push E", "walk-push CF", "walk-push E", "walk-break CF", "walk-break E", "worst")
# (label, file, candidate key): run 2's checkpoints from its session-5 selection, run 3's from session 9's
ROWS = (
    ("run 2, 5.0M", HERE.parent / "run2" / "selection.json", "G1Fall-v0_1_5000000"),
    ("run 3, 5.0M", HERE / "selection_5.0M.json", "G1Fall-v0_1_5000000"),
    ("run 2, 7.6M", HERE.parent / "run2" / "selection.json", "G1Fall-v0_1_7606272"),
    ("run 3, 7.5M", HERE / "selection_7.5M.json", "G1Fall-v0_1_7500000"),
)


def table() -> str:
    lines = ["| checkpoint | seed | " + " | ".join(COLUMNS) + " |", "|---|---|" + "---|" * len(COLUMNS)]
    for label, path, key in ROWS:
        for seed, r in json.loads(path.read_text())[key].items():
            lines.append(f"| {label} | {seed} | " + " | ".join(f"{r[c]:.3f}" for c in COLUMNS) + " |")
    return "\n".join(lines) + "\n"


def main() -> None:
    text = ("# Run 3 (tune trial 37) against run 2 (ppo.yml) at equal steps\n\n"
            "`python benchmarks/select_checkpoints.py RUN --steps N --seeds 3,4 --workers 2`; all 162 configs, 1 rollout.\n"
            "Ratio = ours / the better of DPC and the crouch on the same rollouts; worst = the largest of the six.\n\n"
            + table())
    (HERE / "selection.md").write_text(text)
    print(text)


if __name__ == "__main__":
    main()
