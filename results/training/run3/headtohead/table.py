"""Run 3's pick (13.0M) against the shipped policy (run 2's 14.1M) on fresh seeds, from the committed summaries.

    python benchmarks/select_checkpoints.py logs/ppo/G1Fall-v0_3 --steps 13000000 \\
        --candidate shipped=g1fall/data/ours.onnx --seeds 5,6 --rollouts 2 --workers 2 --out DIR
    # then DIR/seed{5,6}/summary.json, configs.csv and DIR/selection.json copied here

Seeds 5 and 6 are neither the README's (0-2) nor the ones both picks were selected on (3, 4). Per scenario and
seed: the shipped policy's paired difference to run 3 on the same rollouts (relative, with the 95 % bootstrap
interval of the difference over configs × rollouts) and the share of configs where the shipped one is lower.
Writes ``table.md`` here.

    python results/training/run3/headtohead/table.py
"""

from __future__ import annotations

import json
from pathlib import Path

HERE = Path(__file__).resolve().parent
RUN3, SHIPPED = "G1Fall-v0_3_13000000", "shipped"
METRICS = (("contact_force", "CF"), ("motion_energy", "E"), ("actuation_impulse", "AI"))


def main() -> None:
    lines = ["| scenario | seed | " + " | ".join(f"{s}: shipped − run 3 (95 % CI), shipped lower in" for _, s in METRICS)
             + " |", "|---|---|" + "---|" * len(METRICS)]
    for path in sorted(HERE.glob("summary_seed*.json")):
        seed = path.stem.removeprefix("summary_seed")
        summary = json.loads(path.read_text())
        for sc in ("stance-push", "walk-push", "walk-break"):
            cells = []
            for m, _ in METRICS:
                p = summary[sc][SHIPPED]["paired"][RUN3][m]
                ref = summary[sc][RUN3][m]
                lo, hi = (x / ref for x in p["diff_ci95"])
                cells.append(f"{p['diff'] / ref:+.1%} ({lo:+.1%} … {hi:+.1%}), {p['won']:.0%}")
            lines.append(f"| {sc} | {seed} | " + " | ".join(cells) + " |")
    text = ("# Run 3's pick against the shipped policy, seeds 5 and 6 (2 rollouts, all 162 configs)\n\n"
            "Written by `python results/training/run3/headtohead/table.py` from the summaries here. Negative: the "
            "shipped policy (run 2, 14.1M) lower than run 3 at 13.0M.\n\n" + "\n".join(lines) + "\n")
    (HERE / "table.md").write_text(text)
    print(text)


if __name__ == "__main__":
    main()
