"""The benchmark's intervals: a seeded bootstrap over configs, and the paired comparison of two algorithms on the
same configs and rollouts. Used by summary.json (``<metric>_ci95``, ``paired``), the cell view and the report."""

from __future__ import annotations

import numpy as np

BOOTSTRAP_RESAMPLES = 2000


def bootstrap_ci(values: np.ndarray, seed: int = 0, resamples: int = BOOTSTRAP_RESAMPLES) -> list[float] | None:
    """95 % percentile interval of the mean of ``values`` (one per config), resampling the configs.

    A config's value pools its rollouts in the upper mean (the top 5 % of all its samples), so the
    rollouts are not resampled one by one: the interval says how much the grid mean could move on
    another draw of configs like these; the spread over seeds is shown by running other seeds.
    """
    values = np.asarray(values, dtype=np.float64)
    if values.size < 2 or not np.isfinite(values).all():
        return None  # (JSON has no NaN) one config gives no interval
    idx = np.random.default_rng(seed).integers(0, values.size, (resamples, values.size))
    lo, hi = np.percentile(values[idx].mean(axis=1), [2.5, 97.5])
    return [float(lo), float(hi)]


def paired_comparison(mine: np.ndarray, other: np.ndarray) -> dict[str, object]:
    """A learned policy against another algorithm on the same configs and rollouts: the mean difference and
    its 95 % interval (bootstrap over configs), the relative difference and the share of configs won."""
    mine, other = np.asarray(mine, np.float64), np.asarray(other, np.float64)
    d = mine - other
    rel = float(mine.mean() / other.mean() - 1) if other.mean() > 0 else None
    return {"diff": float(d.mean()), "diff_ci95": bootstrap_ci(d), "rel": rel, "won": float((d < 0).mean()),
            "n_configs": int(d.size)}
