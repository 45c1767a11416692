"""The four conditions of `selection_rule.md` for the split file against the shipped one, from the confirm folder.

    .venv/bin/python results/fault_network/decide.py results/fault_network/confirm split 21 22

Reads ``configs_seed<S>.csv`` / ``summary_seed<S>.json`` (every default algorithm, the shipped ``ours`` and the
candidate NAME in the same rollouts) and ``walk-break_6s_seed<S>/``. Ratios are ours / the lowest other default
algorithm (the other learned file left out), as ``results/targets.py`` computes its margins (ratio = 1 − margin).
"""

from __future__ import annotations

import csv
import json
import sys
from collections import defaultdict
from pathlib import Path

SCENARIOS = ("stance-push", "walk-push", "walk-break")
METRICS = ("contact_force", "motion_energy")
SHORT = {"contact_force": "CF", "motion_energy": "E"}
COLUMNS = ("contact_force", "motion_energy", "actuation_impulse", "fall_rate", "critical_contact_force")


def rows(path: Path) -> list[dict]:
    with path.open() as f:
        return list(csv.DictReader(f))


def ratios(summary: dict, who: str, rivals: set[str]) -> dict[tuple[str, str], float]:
    """(scenario, metric) → who's value / the lowest of ``rivals``'."""
    return {(s, m): summary[s][who][m] / min(summary[s][a][m] for a in rivals) for s in SCENARIOS for m in METRICS}


def shares(configs: list[dict], who: str, rivals: set[str], scenario: str) -> dict[str, float]:
    """metric → share of the scenario's configs in which ``who`` is strictly the lowest against ``rivals``."""
    by_cfg: dict[str, dict[str, dict]] = defaultdict(dict)
    for r in configs:
        if r["scenario"] == scenario:
            by_cfg[r["config"]][r["algorithm"]] = r
    out = {}
    for m in METRICS:
        won = [float(algs[who][m]) < min(float(algs[a][m]) for a in rivals) for algs in by_cfg.values()]
        out[m] = sum(won) / len(won)
    return out


def falls(folder: Path, who: str) -> tuple[float, float, list[str]]:
    """(who's walk-break fall rate, DPC's, the actuators at 0.15 m/s where who falls more often than DPC) over 6 s."""
    summary = json.loads((folder / "summary.json").read_text())["walk-break"]
    per: dict[str, dict[str, float]] = defaultdict(dict)
    for r in rows(folder / "configs.csv"):
        if abs(float(r["speed"]) - 0.15) < 1e-9:
            per[r["broken"]][r["algorithm"]] = float(r["fall_rate"])
    worse = [b for b, algs in sorted(per.items()) if algs[who] > algs["dpc"] + 1e-9]
    return summary[who]["fall_rate"], summary["dpc"]["fall_rate"], worse


def main(folder: Path, name: str, seeds: list[int]) -> None:
    rivals_of: dict[str, set[str]] = {}
    table, share_sum = [], {who: defaultdict(float) for who in ("ours", name)}
    verdict = True
    for seed in seeds:
        summary = json.loads((folder / f"summary_seed{seed}.json").read_text())
        configs = rows(folder / f"configs_seed{seed}.csv")
        algs = set(summary["walk-break"])
        for who in ("ours", name):
            rivals_of[who] = algs - {"ours", name, f"{name}-a0"}
        # 1: the push scenarios equal the shipped file's, config by config
        same = all(r_ours[c] == r_new[c] for r_ours, r_new in _pairs(configs, name) for c in COLUMNS)
        new, old = ratios(summary, name, rivals_of[name]), ratios(summary, "ours", rivals_of["ours"])
        wb_new = max(new[("walk-break", m)] for m in METRICS)
        wb_old = max(old[("walk-break", m)] for m in METRICS)
        worst_new, worst_old = max(new.values()), max(old.values())
        fall_new, fall_dpc, worse = falls(folder / f"walk-break_6s_seed{seed}", name)
        for who in ("ours", name):
            for m, v in shares(configs, who, rivals_of[who], "walk-break").items():
                share_sum[who][m] += v / len(seeds)
        cond = [same, fall_new <= fall_dpc and not worse, wb_new < wb_old and worst_new <= worst_old]
        verdict = verdict and all(cond)
        cells = ", ".join(f"{s} {SHORT[m]} {new[(s, m)]:.3f} / {old[(s, m)]:.3f}" for s in SCENARIOS for m in METRICS)
        table.append(f"| {seed} | {'yes' if same else '**no**'} | {fall_new:.0%} vs DPC {fall_dpc:.0%}; "
                     f"{', '.join(worse) or 'none'} | {wb_new:.3f} vs {wb_old:.3f}; worst {worst_new:.3f} vs "
                     f"{worst_old:.3f} | {cells} |")
    drop = {m: share_sum["ours"][m] - share_sum[name][m] for m in METRICS}
    share_ok = all(d <= 0.03 + 1e-9 for d in drop.values())
    verdict = verdict and share_ok
    print(f"| seed | 1. push scenarios = shipped | 2. walk-break falls over 6 s (0.15 m/s actuators where {name} "
          f"falls more) | 3. walk-break worst ratio, {name} vs shipped; six-cell worst | ratios {name} / shipped |")
    print("|---|---|---|---|---|")
    print("\n".join(table))
    print()
    print(f"4. walk-break per-config shares (strictly lowest), mean of seeds {', '.join(map(str, seeds))}: "
          + "; ".join(f"{SHORT[m]} {share_sum[name][m]:.1%} vs shipped {share_sum['ours'][m]:.1%}" for m in METRICS)
          + f" ({'held' if share_ok else 'not held'})")
    print()
    print(f"**{'ships' if verdict else 'does not ship'}** by the rule")


def _pairs(configs: list[dict], name: str):
    """(shipped row, candidate row) per push config."""
    by = {(r["scenario"], r["config"], r["algorithm"]): r for r in configs}
    for (s, c, a), r in by.items():
        if a == "ours" and s in ("stance-push", "walk-push"):
            yield r, by[(s, c, name)]


if __name__ == "__main__":
    if len(sys.argv) < 4:
        sys.exit("usage: decide.py CONFIRM_DIR NAME SEED [SEED ...]")
    main(Path(sys.argv[1]), sys.argv[2], [int(s) for s in sys.argv[3:]])
