# Probe: wrote results/training/run{4..27}/selection.md (every fine-tune of run 2's 14.1M stayed within the seed spread).
"""A fine-tune's checkpoints against the shipped policy on the held-out seeds 3 and 4, from committed selection files.

Every checkpoint was scored by ``benchmarks/select_checkpoints.py RUN --steps N --seeds 3,4 --workers 2
[--trigger detector]`` (all 162 configs, 1 rollout; the shipped policy once, beside one of the checkpoints). The
ratio is ours / the better of DPC and the crouch on the same rollouts (< 1: ours lower); under the fall detector
every algorithm takes over when the detector fires (ours@det / the better of dpc@det and crouch@det), and rollouts
in which it never fires are the walker's for every algorithm, so they pull every ratio towards 1. Reads the run
folder's ``selection_det_*.json`` (or, with ``--oracle``, ``selection_oracle_*.json``) and writes its
``selection.md``.

    python results/probes/selection_table.py results/training/run4
    python results/probes/selection_table.py results/training/run8 --oracle
    python results/probes/selection_table.py results/training/run18 --oracle --shipped "run 9, 15.6M"

``--shipped``: what the candidate named ``shipped`` was when the run was selected (default: run 2's 14.1M, shipped
until session 12).
"""

from __future__ import annotations

import json
import re
import sys
from pathlib import Path

COLUMNS = ("stance-push CF", "stance-push E", "walk-push CF", "walk-push E", "walk-break CF", "walk-break E", "worst")


def candidates(folder: Path, run: str, kind: str = "det",
               shipped: str = "run 2, 14.1M") -> dict[str, dict[str, dict[str, float]]]:
    """{label: {seed: ratios}}: the shipped policy first, then the run's checkpoints by step."""
    found: dict[str, dict] = {}
    steps: dict[str, int] = {}
    for path in sorted(folder.glob(f"selection_{kind}_*.json")):
        for key, per_seed in json.loads(path.read_text()).items():
            if m := re.fullmatch(r"G1Fall-v0_\d+_(\d+)", key):
                label = f"{run}, {int(m.group(1)) / 1e6:.1f}M"
                steps[label] = int(m.group(1))
            else:  # another candidate: the shipped policy of the time or an exported checkpoint
                label = f"shipped ({shipped})" if key == "shipped" else key
                steps[label] = 0 if key == "shipped" else 1
            found[label] = per_seed
    return {k: found[k] for k in sorted(found, key=steps.get)}


def main() -> None:
    args = sys.argv[1:]
    oracle = "--oracle" in args
    args = [a for a in args if a != "--oracle"]
    shipped = "run 2, 14.1M"
    if "--shipped" in args:
        i = args.index("--shipped")
        if i + 1 >= len(args):
            sys.exit("usage: --shipped needs a description, e.g. --shipped \"run 9, 15.6M\"")
        shipped = args[i + 1]
        del args[i : i + 2]
    if len(args) != 1 or not Path(args[0]).is_dir():
        sys.exit(f"usage: python {sys.argv[0]} RESULTS_FOLDER [--oracle] [--shipped TEXT] (e.g. results/training/run4)")
    folder = Path(args[0])
    run = folder.name.replace("run", "run ")
    lines = ["| candidate | seed | " + " | ".join(COLUMNS) + " |", "|---|---|" + "---|" * len(COLUMNS)]
    for label, per_seed in candidates(folder, run, "oracle" if oracle else "det", shipped).items():
        for seed, r in per_seed.items():
            lines.append(f"| {label} | {seed} | " + " | ".join(f"{r[c]:.3f}" for c in COLUMNS) + " |")
    how = ("with the oracle trigger (seeds 3 and 4)", "ratio = ours / the better of DPC and the crouch") if oracle else (
        "under the fall detector (seeds 3 and 4)", "ratio = ours@det / the better of dpc@det and crouch@det")
    command = (f"python results/probes/selection_table.py {args[0]}" + (" --oracle" if oracle else "")
               + (f" --shipped \"{shipped}\"" if shipped != "run 2, 14.1M" else ""))
    text = (f"# {run.capitalize()} against the shipped policy {how[0]}\n\n"
            f"Written by `{command}` from the committed selection files; {how[1]}.\n\n" + "\n".join(lines) + "\n")
    (folder / "selection.md").write_text(text)
    print(text)


if __name__ == "__main__":
    main()
