"""Two policies head to head on fresh seeds, from the committed summaries of one ``select_checkpoints.py`` run.

    python benchmarks/select_checkpoints.py RUN --steps N --candidate shipped=g1fall/data/ours.onnx \\
        --seeds 5,6 --rollouts 2 --workers 2 [--trigger detector] --out DIR
    # then DIR/seed{5,6}/summary.json copied to FOLDER/summary_seed{5,6}.json (configs.csv beside, optional)
    python results/training/headtohead.py FOLDER A B "A's description" "B's description"

Per scenario and seed: A's paired difference to B on the same rollouts (relative to B, with the 95 % bootstrap
interval of the difference over configs × rollouts) and the share of configs where A is lower. A and B are the
names the summaries store (``G1Fall-v0_3_13000000``, ``shipped``; ``shipped@det`` under the fall detector).
Writes FOLDER/table.md (or FOLDER/table_<suffix>.md with ``--suffix``).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from g1fall.bench.scenarios import SCENARIOS

METRICS = (("contact_force", "CF"), ("motion_energy", "E"), ("actuation_impulse", "AI"))


def table(folder: Path, a: str, b: str, a_text: str, b_text: str, pattern: str = "summary_seed*.json") -> str:
    """The markdown table of A − B for every summary in ``folder``."""
    lines = ["| scenario | seed | " + " | ".join(f"{s}: A − B (95 % CI), A lower in" for _, s in METRICS) + " |",
             "|---|---|" + "---|" * len(METRICS)]
    seeds = []
    for path in sorted(folder.glob(pattern)):
        seed = path.stem.split("seed")[-1]
        seeds.append(seed)
        summary = json.loads(path.read_text())
        for sc in SCENARIOS:
            cells = []
            for m, _ in METRICS:
                p = summary[sc][a]["paired"][b][m]
                ref = summary[sc][b][m]
                lo, hi = (x / ref for x in p["diff_ci95"])
                cells.append(f"{p['diff'] / ref:+.1%} ({lo:+.1%} … {hi:+.1%}), {p['won']:.0%}")
            lines.append(f"| {sc} | {seed} | " + " | ".join(cells) + " |")
    if not seeds:
        raise SystemExit(f"no {pattern} in {folder}")
    return (f"# {a_text} against {b_text}, seeds {', '.join(seeds)}\n\n"
            f"Written by `python results/training/headtohead.py` from the summaries here. A = {a_text} (`{a}`), "
            f"B = {b_text} (`{b}`); negative: A lower (less damage) than B on the same rollouts.\n\n"
            + "\n".join(lines) + "\n")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("folder", type=Path)
    ap.add_argument("a")
    ap.add_argument("b")
    ap.add_argument("a_text")
    ap.add_argument("b_text")
    ap.add_argument("--pattern", default="summary_seed*.json")
    ap.add_argument("--suffix", default="")
    args = ap.parse_args()
    text = table(args.folder, args.a, args.b, args.a_text, args.b_text, args.pattern)
    out = args.folder / (f"table_{args.suffix}.md" if args.suffix else "table.md")
    out.write_text(text)
    print(text)


if __name__ == "__main__":
    main()
