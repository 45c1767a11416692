# Probe: wrote results/training/run*/headtohead/table*.md (runs 3-25 head to head with the shipped file on fresh seeds).
"""Two policies head to head on fresh seeds, from the committed summaries of one ``select_checkpoints.py`` run.

    python benchmarks/select_checkpoints.py RUN --steps N --candidate shipped=g1fall/data/ours.onnx \\
        --seeds 5,6 --rollouts 2 --workers 2 [--trigger detector] --out DIR
    # then DIR/seed{5,6}/summary.json copied to FOLDER/summary_seed{5,6}.json (configs.csv beside, optional)
    python results/probes/headtohead.py FOLDER A B "A's description" "B's description" [--rivals crouch,dpc]

Per scenario and seed: A's paired difference to B on the same rollouts (relative to B, with the 95 % bootstrap
interval of the difference over configs × rollouts) and the share of configs where A is lower. A and B are the
names the summaries store (``G1Fall-v0_3_13000000``, ``shipped``; ``shipped@det`` under the fall detector).
``--rivals``: a second table with the share of configs in which A and B each have less than every named rival
(the scripted controllers the same run holds): the per-config shares a grand mean hides.
Writes FOLDER/table.md (or FOLDER/table_<suffix>.md with ``--suffix``).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from g1fall.bench.scenarios import SCENARIOS


def fail(message: str) -> None:
    """Bad input: one line on stderr, exit status 2."""
    sys.stderr.write(f"error: {message}\n")
    raise SystemExit(2)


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
        fail(f"no {pattern} in {folder}")
    return (f"# {a_text} against {b_text}, seeds {', '.join(seeds)}\n\n"
            f"Written by `python results/probes/headtohead.py` from the summaries here. A = {a_text} (`{a}`), "
            f"B = {b_text} (`{b}`); negative: A lower (less damage) than B on the same rollouts.\n\n"
            + "\n".join(lines) + "\n")


def _share(configs: list[dict[str, dict[str, float]]], who: str, metric: str, beaten: list[str]) -> str:
    """The share of ``configs`` (algorithm -> metric -> value) in which ``who`` has less ``metric`` than every one
    of ``beaten``."""
    won = sum(all(c[who][metric] < c[r][metric] for r in beaten) for c in configs)
    return f"{won / len(configs):.0%}"


def rival_table(folder: Path, a: str, b: str, rivals: list[str], pattern: str = "summary_seed*.json") -> str:
    """Per scenario and seed, the share of configs where A, and where B, is lower than each rival and than all
    of them (from the configs_seed<N>.csv beside each summary)."""
    import csv
    from collections import defaultdict

    lines = ["| scenario | seed | " + " | ".join(f"{s}: A / B lower than {r}" for _, s in METRICS[:2] for r in rivals)
             + " | " + " | ".join(f"{s}: A / B lower than all" for _, s in METRICS[:2]) + " |",
             "|---|---|" + "---|" * (2 * len(rivals) + 2)]
    for path in sorted(folder.glob(pattern)):
        seed = path.stem.split("seed")[-1]
        rows_file = folder / f"configs_seed{seed}.csv"
        if not rows_file.is_file():
            fail(f"--rivals needs {rows_file} beside {path.name}")
        values: dict[tuple[str, str], dict[str, dict[str, float]]] = defaultdict(dict)
        with rows_file.open() as f:
            for r in csv.DictReader(f):
                values[(r["scenario"], r["config"])][r["algorithm"]] = {m: float(r[m]) for m, _ in METRICS[:2]}
        names = {name for v in values.values() for name in v}
        missing = [n for n in (a, b, *rivals) if n not in names]
        if missing:
            fail(f"bad name(s) {', '.join(missing)} for {rows_file}; accepted: {', '.join(sorted(names))}")
        for sc in SCENARIOS:
            configs = [v for (s_, _), v in values.items() if s_ == sc]
            if not configs:
                continue
            cells = [f"{_share(configs, a, m, [r])} / {_share(configs, b, m, [r])}" for m, _ in METRICS[:2] for r in rivals]
            cells += [f"{_share(configs, a, m, rivals)} / {_share(configs, b, m, rivals)}" for m, _ in METRICS[:2]]
            lines.append(f"| {sc} | {seed} | " + " | ".join(cells) + " |")
    return ("\nShare of configs in which A, and B, has less than each rival (same rollouts):\n\n" + "\n".join(lines)
            + "\n")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("folder", type=Path)
    ap.add_argument("a")
    ap.add_argument("b")
    ap.add_argument("a_text")
    ap.add_argument("b_text")
    ap.add_argument("--pattern", default="summary_seed*.json")
    ap.add_argument("--suffix", default="")
    ap.add_argument("--rivals", default="", help="comma list of algorithms in the same run, e.g. crouch,dpc")
    args = ap.parse_args()
    text = table(args.folder, args.a, args.b, args.a_text, args.b_text, args.pattern)
    rivals = [r for r in args.rivals.split(",") if r]
    if rivals:
        text += rival_table(args.folder, args.a, args.b, rivals, args.pattern)
    out = args.folder / (f"table_{args.suffix}.md" if args.suffix else "table.md")
    out.write_text(text)
    print(text)


if __name__ == "__main__":
    main()
