"""Run 3 (the tuned recipe) against run 2 (the shipped recipe) on the training selection subset, step for step.

Reads ``results/training/run{2,3}/eval.csv`` (the 16-config selection subset every 250k steps, seed 0's run,
each metric against the best scripted controller on the same rollouts) and writes ``curves.png`` beside this
file. The subset is what checkpoints are picked on, not what ships: the held-out comparison is
``benchmarks/select_checkpoints.py`` at seeds 3 and 4.

    python results/training/run3/curves.py
"""

from __future__ import annotations

import csv
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

HERE = Path(__file__).resolve().parent
RUNS = {"run 2: hyperparams/ppo.yml (shipped)": HERE.parent / "run2" / "eval.csv",
        "run 3: tune trial 37 (best.yml)": HERE / "eval.csv"}
PANELS = (("contact_force", "scripted_contact_force", "contact force / best scripted"),
          ("motion_energy", "scripted_motion_energy", "motion energy / best scripted"),
          ("score_vs_scripted", None, "score (mean(CF, E) + 0.1 ln AI)"))


def main() -> None:
    fig, axes = plt.subplots(1, len(PANELS), figsize=(15, 4), sharex=True)
    for label, path in RUNS.items():
        rows = list(csv.DictReader(open(path)))
        steps = np.array([float(r["timesteps"]) for r in rows]) / 1e6
        for ax, (metric, ref, title) in zip(axes, PANELS):
            y = np.array([float(r[metric]) / (float(r[ref]) if ref else 1.0) for r in rows])
            ax.plot(steps, y, marker=".", label=label)
            ax.set_title(title)
            ax.set_xlabel("env steps (M)")
            ax.axhline(1.0, color="grey", lw=0.5)
    axes[0].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(HERE / "curves.png", dpi=110)
    print(f"wrote {HERE / 'curves.png'}")


if __name__ == "__main__":
    main()
