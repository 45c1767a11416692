"""The cell view: each algorithm's damage per cell of the grid and per push direction, paired against a learned
policy, so that a loss inside one factor is visible beside the scenario means that average it away.

A *cell* is what was pushed or broken and how hard: (scenario, pushed body, force) for the push scenarios and
(walk-break, failed actuator) for walk-break; the walking speeds and the push directions are pooled inside it
(walk-break's speeds too: one config per cell would give no interval and a share won of 0 or 1). A *direction*
group pools one push direction's bodies, forces and speeds. Per group and algorithm:

- the mean over the group's configs of each metric (a config's value: its object-averaged upper mean, as in
  ``configs.csv``) and of the fall rate;
- against the reference (``ours`` when present): the paired difference reference − algorithm on the configs both
  ran, with its 95 % interval over those configs, and the share of them the reference won (the same
  :func:`~g1fall.bench.stats.paired_comparison` as summary.json's ``paired`` entries);
- the Baseline's fall rate in the group, and ``hardest`` where it is ≥ :data:`HARDEST_FALL_RATE`: the pushes that
  topple the walker, the falls that break robots.

Input rows are ``configs.csv`` rows (strings as written, or numbers); ``g1fall evaluate`` writes the view as
``cells.csv`` and ``directions.csv`` beside configs.csv, and ``g1fall report`` computes it from configs.csv.
"""

from __future__ import annotations

import csv
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path

import numpy as np

from g1fall.bench.metrics import METRICS
from g1fall.bench.scenarios import SCENARIOS
from g1fall.bench.stats import paired_comparison

CELL_FACTORS = {"stance-push": ("body", "force"), "walk-push": ("body", "force"), "walk-break": ("broken",)}
HARDEST_FALL_RATE = 0.9  # the Baseline (the walker alone) falls in at least this share of the cell's rollouts
HARDEST_OF = "baseline"
REFERENCE = "ours"
NUMERIC_FACTORS = ("force", "direction", "speed")
VALUES = (*METRICS, "fall_rate")
VIEWS = ("cells", "directions")
KEY_COLUMNS = {"cells": ("scenario", "shift", "body", "broken", "force"), "directions": ("scenario", "shift", "direction")}


def reference_of(algorithms: Iterable[str], learned: Iterable[str] = ()) -> str | None:
    """The algorithm the others are paired against: ``ours`` when present, else the first learned one, else none."""
    algorithms, learned = list(algorithms), [a for a in learned if a in set(algorithms)]
    if REFERENCE in algorithms:
        return REFERENCE
    return learned[0] if learned else None


def _factors(scenario: str, view: str) -> tuple[str, ...]:
    if view == "directions":
        return ("direction",)
    return CELL_FACTORS.get(scenario, ("body", "force"))


def _level(row: Mapping, factor: str) -> str:
    value = row.get(factor, "")
    value = "" if value is None else value
    if factor in NUMERIC_FACTORS and value != "":
        return f"{float(value):g}"
    return str(value)


def view(rows: Iterable[Mapping], kind: str = "cells", reference: str | None = REFERENCE) -> list[dict]:
    """The cell view (``kind="cells"``) or the direction view (``"directions"``) of configs.csv ``rows``: one dict
    per (group, algorithm), groups in the paper's scenario order then by factor level, algorithms in the order
    they first appear. A scenario with a single push direction has no direction view. ``reference`` names the
    algorithm the others are paired against (none: no paired columns)."""
    if kind not in VIEWS:
        raise ValueError(f"bad view '{kind}'; accepted: {', '.join(VIEWS)}")
    groups: dict[tuple, dict[str, dict[str, dict[str, float]]]] = {}
    first_seen: dict[str, dict[str, int]] = {}
    directions: dict[tuple[str, str], set[str]] = {}
    alg_order: dict[str, None] = {}
    for r in rows:
        scenario, shift = str(r["scenario"]), str(r.get("shift") or "")
        factors = _factors(scenario, kind)
        levels = tuple(_level(r, f) for f in factors)
        for f, lvl in zip(factors, levels):
            first_seen.setdefault(f, {}).setdefault(lvl, len(first_seen.get(f, {})))
        directions.setdefault((scenario, shift), set()).add(_level(r, "direction"))
        alg = str(r["algorithm"])
        alg_order.setdefault(alg, None)
        key = (scenario, shift, factors, levels)
        groups.setdefault(key, {}).setdefault(alg, {})[str(r["config"])] = {v: float(r[v]) for v in VALUES}
    if kind == "directions":  # one direction (walk-break, a one-direction grid): the scenario mean, not a view
        groups = {k: v for k, v in groups.items() if len(directions[(k[0], k[1])]) > 1}

    def order(key: tuple) -> tuple:
        scenario, shift, factors, levels = key
        scen = SCENARIOS.index(scenario) if scenario in SCENARIOS else len(SCENARIOS)
        lv = tuple((float(lvl), "") if f in NUMERIC_FACTORS and lvl else (first_seen[f][lvl], lvl)
                   for f, lvl in zip(factors, levels))
        return (scen, scenario, shift != "", shift, lv)

    out = []
    for key in sorted(groups, key=order):
        scenario, shift, factors, levels = key
        per_alg = groups[key]
        base = dict.fromkeys(KEY_COLUMNS[kind], "")
        base.update(scenario=scenario, shift=shift, **dict(zip(factors, levels)))
        hardest_of = per_alg.get(HARDEST_OF)
        base_fall = float(np.mean([c["fall_rate"] for c in hardest_of.values()])) if hardest_of else None
        ref = per_alg.get(reference) if reference else None
        for alg in (a for a in alg_order if a in per_alg):
            configs = per_alg[alg]
            entry = {**base, "algorithm": alg, "n_configs": len(configs),
                     **{v: float(np.mean([c[v] for c in configs.values()])) for v in VALUES},
                     "baseline_fall_rate": base_fall,
                     "hardest": None if base_fall is None else base_fall >= HARDEST_FALL_RATE,
                     "reference": reference if ref is not None else None}
            common = [c for c in configs if ref is not None and alg != reference and c in ref]
            entry["n_paired"] = len(common)
            for m in METRICS:
                cmp = paired_comparison([ref[c][m] for c in common], [configs[c][m] for c in common]) \
                    if common else None
                ci = cmp["diff_ci95"] if cmp else None
                entry[f"{m}_diff"] = cmp["diff"] if cmp else None
                entry[f"{m}_diff_lo"], entry[f"{m}_diff_hi"] = ci if ci else (None, None)
                entry[f"{m}_won"] = cmp["won"] if cmp else None
            out.append(entry)
    return out


def columns(kind: str) -> list[str]:
    """The CSV columns of a view, in order."""
    paired = [f"{m}_{s}" for m in METRICS for s in ("diff", "diff_lo", "diff_hi", "won")]
    return [*KEY_COLUMNS[kind], "algorithm", "n_configs", *VALUES, "baseline_fall_rate", "hardest", "reference",
            "n_paired", *paired]


def _text(value) -> str:
    if value is None:
        return ""
    if isinstance(value, bool):
        return "1" if value else "0"
    if isinstance(value, float):
        return f"{value:.6g}"
    return str(value)


def write(path: Path, entries: Sequence[Mapping], kind: str) -> Path:
    """One view as CSV: one row per (group, algorithm); empty where a value does not apply (no Baseline, no
    reference, the reference's own row, one config: no interval)."""
    with open(path, "w", newline="") as f:
        writer = csv.writer(f)
        cols = columns(kind)
        writer.writerow(cols)
        writer.writerows([_text(e.get(c)) for c in cols] for e in entries)
    return path


def write_views(out: Path, rows: Sequence[Mapping], learned: Iterable[str] = ()) -> dict[str, list[dict]]:
    """``cells.csv`` and ``directions.csv`` in ``out`` from configs.csv ``rows``, paired against
    :func:`reference_of` the algorithms and the ``learned`` labels."""
    reference = reference_of(dict.fromkeys(str(r["algorithm"]) for r in rows), learned)
    views = {kind: view(rows, kind, reference) for kind in VIEWS}
    for kind, entries in views.items():
        write(out / f"{kind}.csv", entries, kind)
    return views
