# Probe: wrote results/training/speed/{summary.md,eval_curves.csv,curves.png} and speed/1m/ (learning per sample, issue #12).
"""Learning per sample, old training path against new (issue #12), from the runs of ``speed_run.sh``.

Reads ``logs/speedcmp/<path>_s<seed>/ppo/G1Fall-v0_1/{eval.csv,progress.csv}``, writes into ``--out`` (default:
results/training/speed/) ``eval_curves.csv`` (every evaluation of every run), ``curves.png`` (the evaluation subset's contact force,
motion energy and score over env steps) and ``summary.md`` (the table the README quotes). The score is
``score_vs_scripted`` (against the better of DPC and the crouch) in newer runs, ``score_vs_dpc`` in older ones
(the 0.5M comparison in this folder).

    python results/probes/speed_compare.py [--logs logs/speedcmp] [--out results/training/speed]
    python results/probes/speed_compare.py --logs logs/speedcmp_1m --out results/training/speed/1m
"""

from __future__ import annotations

import argparse
import csv
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

HERE = Path(__file__).resolve().parents[1] / "training" / "speed"
METRICS = ("contact_force", "motion_energy", "score")
PATHS = {"old": "old path: DummyVecEnv(4), 1 learner thread", "new": "new path: SharedMemoryVecEnv(16), all cores"}


def load(logs: Path) -> dict[tuple[str, int], dict[str, np.ndarray]]:
    runs = {}
    for run_dir in sorted(logs.glob("*_s*")):
        if not run_dir.is_dir():
            continue
        path, seed = run_dir.name.rsplit("_s", 1)
        found = sorted(run_dir.glob("ppo/G1Fall-v0_*/eval.csv"))
        if not found:
            continue
        rows = list(csv.DictReader(open(found[-1])))
        score = "score_vs_scripted" if "score_vs_scripted" in rows[0] else "score_vs_dpc"
        data = {k: np.array([float(r[k]) for r in rows]) for k in ("timesteps", "contact_force", "motion_energy")}
        data["score"] = np.array([float(r[score]) for r in rows])
        progress = list(csv.DictReader(open(found[-1].parent / "progress.csv")))
        rates = [float(r["time/env_steps_per_s"]) for r in progress if r.get("time/env_steps_per_s")]
        data["steps_per_s"] = np.array(rates[-1:] or [np.nan])
        runs[(path, int(seed))] = data
    return runs


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--logs", type=Path, default=Path("logs/speedcmp"))
    parser.add_argument("--out", type=Path, default=HERE)
    args = parser.parse_args()
    runs = load(args.logs)
    if not runs:
        raise SystemExit(f"no runs with eval.csv under {args.logs}")
    out = args.out
    out.mkdir(parents=True, exist_ok=True)
    with open(out / "eval_curves.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["path", "seed", "timesteps", *METRICS])
        for (path, seed), d in sorted(runs.items()):
            for i in range(len(d["timesteps"])):
                w.writerow([path, seed, int(d["timesteps"][i]), *(f"{d[m][i]:.6g}" for m in METRICS)])

    fig, axes = plt.subplots(1, len(METRICS), figsize=(5 * len(METRICS), 3.6))
    for ax, metric in zip(axes, METRICS):
        for (path, seed), d in sorted(runs.items()):
            ax.plot(d["timesteps"] / 1e6, d[metric], "-o" if path == "new" else "--s", ms=3,
                    color="C0" if path == "new" else "C1", alpha=0.5 + 0.25 * (seed % 2),
                    label=f"{path}, seed {seed}")
        ax.set_xlabel("env steps (M)")
        ax.set_title(metric.replace("_", " ") + (" (lower is better)"))
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out / "curves.png", dpi=110)

    # per path: the mean over seeds of each metric averaged over the second half of the curve, the spread
    # between seeds, and each run's own end-to-end rate (progress.csv, evaluations included)
    lines = ["| path | seeds | " + " | ".join(f"{m}, 2nd half (mean ± half range over seeds)" for m in METRICS)
             + " | final eval | run steps/s |", "|---" * (len(METRICS) + 4) + "|"]
    for path in ("old", "new"):
        seeds = sorted(s for p, s in runs if p == path)
        if not seeds:
            continue
        cells = []
        for m in METRICS:
            per_seed = [np.mean(runs[(path, s)][m][len(runs[(path, s)][m]) // 2:]) for s in seeds]
            cells.append(f"{np.mean(per_seed):.4g} ± {(max(per_seed) - min(per_seed)) / 2:.2g}")
        finals = ", ".join(f"{runs[(path, s)]['score'][-1]:.3f}@{int(runs[(path, s)]['timesteps'][-1]):,}"
                           for s in seeds)
        rates = ", ".join(f"{runs[(path, s)]['steps_per_s'][0]:,.0f}" for s in seeds)
        lines.append(f"| {PATHS[path]} | {', '.join(map(str, seeds))} | " + " | ".join(cells)
                     + f" | {finals} | {rates} |")
    (out / "summary.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
