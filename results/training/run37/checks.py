"""Run 37's confirm conditions (selection_rule.md) for the pick against the shipped file, walk-break at seeds 23 / 24.

    .venv/bin/python results/training/run37/checks.py run37_<STEPS>

Falls over 6 s and per-config shares with `results/fault_network/decide.py`'s functions; worst ratios with
`walk_break_table.py`'s.
"""

from __future__ import annotations

import csv
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "fault_network"))
from decide import falls, shares  # noqa: E402
from walk_break_table import RIVALS, ratios  # noqa: E402

CONFIRM = Path(__file__).resolve().parent / "confirm"
SEEDS = (23, 24)


def main(pick: str) -> None:
    ok, share_sum = True, {who: {"contact_force": 0.0, "motion_energy": 0.0} for who in ("ours", pick)}
    print(f"| seed | {pick} walk-break worst / shipped's | falls over 6 s: {pick} / shipped / DPC | 0.15 m/s actuators where "
          f"{pick} falls more than DPC |")
    print("|---|---|---|---|")
    for seed in SEEDS:
        r = ratios(json.loads((CONFIRM / f"seed{seed}" / "summary.json").read_text()))
        window = CONFIRM / f"walk-break_6s_seed{seed}"
        f_pick, f_dpc, worse = falls(window, pick)
        f_ours, _, _ = falls(window, "ours")
        with (CONFIRM / f"seed{seed}" / "configs.csv").open() as f:
            rows = list(csv.DictReader(f))
        for who in ("ours", pick):
            for m, v in shares(rows, who, set(RIVALS), "walk-break").items():
                share_sum[who][m] += v / len(SEEDS)
        held = r[pick]["worst"] < r["ours"]["worst"] and f_pick <= f_dpc and not worse
        ok = ok and held
        print(f"| {seed} | {r[pick]['worst']:.3f} / {r['ours']['worst']:.3f} | {f_pick:.0%} / {f_ours:.0%} / "
              f"{f_dpc:.0%} | {', '.join(worse) or 'none'} |")
    drops = {m: share_sum["ours"][m] - share_sum[pick][m] for m in share_sum["ours"]}
    ok = ok and all(d <= 0.03 + 1e-9 for d in drops.values())
    print()
    print("walk-break shares (strictly lowest against the default rivals), mean of seeds 23, 24: "
          + "; ".join(f"{m} {share_sum[pick][m]:.1%} vs shipped {share_sum['ours'][m]:.1%}" for m in drops))
    print(f"\n**{'ships' if ok else 'does not ship'}** by the rule")


if __name__ == "__main__":
    if len(sys.argv) != 2:
        sys.exit("usage: checks.py run37_<STEPS>")
    main(sys.argv[1])
