# Probe: wrote results/training/run20/gate/table.md (run 20's candidates behind DPC's stiff hold).
"""One table of run 20's gate evaluation (results/training/run20/gate/*.md, written by run20_gate_eval.sh): per policy,
scenario and seed, ours at the event and ours behind the stiff hold (fall rate / contact force / motion energy),
with DPC and the crouch of the same rollouts.

    python results/probes/run20_gate_table.py > results/training/run20/gate/table.md
"""

from __future__ import annotations

import re
import sys
from pathlib import Path

GATE = Path(__file__).resolve().parents[1] / "training" / "run20" / "gate"
COLUMNS = ("dpc", "crouch", "ours", "ours@hold")
SCENARIO_ORDER = ("walk-break", "stance-push", "walk-push")
NAME = re.compile(r"^(?P<policy>.+)_(?P<scenario>walk-break|stance-push|walk-push)_seed(?P<seed>\d+)\.md$")


def summary(path: Path) -> dict[str, str]:
    """{algorithm: "fall rate / CF / E"} from the file's last table."""
    rows = {}
    for line in path.read_text().splitlines():
        cells = [c.strip() for c in line.strip("|").split("|")]
        if len(cells) == 5 and cells[0] in COLUMNS and "%" in cells[1]:
            rows[cells[0]] = f"{cells[1]} / {cells[2]} / {cells[3]}" + (f" ({cells[4]} s)" if "@" in cells[0] else "")
    return rows


def main() -> None:
    found = [(m, p) for p in GATE.glob("*.md") if (m := NAME.match(p.name))]
    if not found:
        print(f"error: no gate files in {GATE}; run gate_eval.sh first", file=sys.stderr)
        sys.exit(2)
    print("fall rate / contact force (N) / motion energy (J); ours@hold: DPC's stiff hold until hyperparams/release.yml "
          "fires (median takeover after the event)\n")
    print(f"| policy | scenario | seed | {' | '.join(COLUMNS)} |\n|---|---|---|{'---|' * len(COLUMNS)}")
    found.sort(key=lambda mp: (SCENARIO_ORDER.index(mp[0]["scenario"]), mp[0]["seed"], mp[0]["policy"]))
    for m, path in found:
        rows = summary(path)
        print(f"| {m['policy']} | {m['scenario']} | {m['seed']} | {' | '.join(rows.get(c, '–') for c in COLUMNS)} |")


if __name__ == "__main__":
    main()
