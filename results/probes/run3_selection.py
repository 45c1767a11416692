# Probe: wrote results/training/run3/selection.md (the tuned recipe, trial 37, does not beat run 2's).
"""Run 3 against run 2 at (about) equal steps on the held-out selection grids, from the committed selection files.

Both runs' checkpoints were scored by ``benchmarks/select_checkpoints.py`` on all 162 configs, 1 rollout, seeds
3 and 4 (never the README's seeds), as ours / the better of DPC and the crouch on the same rollouts (< 1: ours
lower); the scripted rollouts are the same in every run, so the rows compare. Each run's pick is the checkpoint
whose worst ratio, over the six and both seeds, is lowest (how run 2's shipped 14.1M checkpoint was chosen).
Writes ``results/training/run3/selection.md``.

    python results/probes/run3_selection.py
"""

from __future__ import annotations

import json
import re
from pathlib import Path

HERE = Path(__file__).resolve().parents[1] / "training" / "run3"
COLUMNS = ("stance-push CF", "stance-push E", "walk-push CF", "walk-push E", "walk-break CF", "walk-break E", "worst")
# run 2: its session-5 selection (5.0M, 7.6M) and session-6 one (10.1M-15.1M); run 3: every selection_*.json here
RUN2_FILES = (HERE.parent / "run2" / "selection.json", HERE.parent / "run2" / "selection_15M.json")


def checkpoints(files) -> dict[int, dict[str, dict[str, float]]]:
    """{steps: {seed: ratios}} of the run checkpoints (keys ``<run folder>_<steps>``) in ``files``."""
    out = {}
    for path in files:
        for key, per_seed in json.loads(path.read_text()).items():
            if m := re.fullmatch(r"G1Fall-v0_\d+_(\d+)", key):
                out[int(m.group(1))] = per_seed
    return dict(sorted(out.items()))


def run2() -> dict[int, dict[str, dict[str, float]]]:
    return checkpoints(RUN2_FILES)


def run3() -> dict[int, dict[str, dict[str, float]]]:
    return checkpoints(sorted(HERE.glob("selection_*.json")))


def worst(per_seed: dict[str, dict[str, float]]) -> float:
    return max(r["worst"] for r in per_seed.values())


def pick(run: dict[int, dict]) -> int:
    """The checkpoint with the lowest worst ratio over both seeds."""
    return min(run, key=lambda n: worst(run[n]))


def rows(label: str, steps: int, per_seed: dict) -> list[str]:
    return [f"| {label}, {steps / 1e6:.2f}M | {seed} | " + " | ".join(f"{r[c]:.3f}" for c in COLUMNS) + " |"
            for seed, r in per_seed.items()]


def table() -> str:
    r2, r3 = run2(), run3()
    lines = ["| checkpoint | seed | " + " | ".join(COLUMNS) + " |", "|---|---|" + "---|" * len(COLUMNS)]
    shown: set[int] = set()
    for n in r3:
        near = min(r2, key=lambda m: abs(m - n))  # run 2's checkpoint at about the same step
        if near not in shown:
            lines += rows("run 2", near, r2[near])
            shown.add(near)
        lines += rows("run 3", n, r3[n])
    return "\n".join(lines) + "\n"


def verdict() -> str:
    r2, r3 = run2(), run3()
    b2, b3 = pick(r2), pick(r3)
    mean = lambda per_seed, c: sum(r[c] for r in per_seed.values()) / len(per_seed)  # noqa: E731
    lines = ["| pick | " + " | ".join(COLUMNS) + " |", "|---|" + "---|" * len(COLUMNS)]
    for label, n, run in (("run 2", b2, r2), ("run 3", b3, r3)):
        lines.append(f"| {label}, {n / 1e6:.2f}M (worst at either seed {worst(run[n]):.3f}) | "
                     + " | ".join(f"{mean(run[n], c):.3f}" for c in COLUMNS) + " |")
    return ("Each run's pick (lowest worst ratio over both seeds; columns: mean of seeds 3 and 4):\n\n"
            + "\n".join(lines) + "\n")


def main() -> None:
    text = ("# Run 3 (tune trial 37) against run 2 (ppo.yml) at equal steps\n\n"
            "`python benchmarks/select_checkpoints.py RUN --steps N --seeds 3,4 --workers 2`; all 162 configs, 1 rollout.\n"
            "Ratio = ours / the better of DPC and the crouch on the same rollouts; worst = the largest of the six.\n"
            "Written by `python results/probes/run3_selection.py` from the committed selection files.\n\n"
            + table() + "\n" + verdict())
    (HERE / "selection.md").write_text(text)
    print(text)


if __name__ == "__main__":
    main()
