"""Check a candidate against issue #13's targets as if it were shipped: copy a folder's evaluations with it as "ours".

    .venv/bin/python results/training/as_ours.py results/training/run33/confirm run33 results/training/run33/confirm/run33
    .venv/bin/python results/targets.py results/training/run33/confirm/run33

``results/targets.py`` judges the algorithm named ``ours`` against every other algorithm in the files. A candidate
evaluated beside the shipped file (``-a NAME=FILE.onnx``, in the same rollouts) is judged the same way by copying
``summary_seed<N>.json``, ``configs_seed<N>.csv`` and ``run_seed<N>.json`` with the shipped ``ours`` renamed to
``shipped`` and left out of the rivals, and NAME renamed to ``ours`` (the longer-window walk-break runs beside
them, ``walk-break_<W>s_seed<N>/``, alike); its a = 0 controller stays ``ours-a0`` (the
same gated crouch: the rollouts of ``NAME-a0`` and ``ours-a0`` are identical, so only one is kept).
"""

from __future__ import annotations

import csv
import json
import sys
from pathlib import Path


def rename(name: str, candidate: str) -> str | None:
    """The name an algorithm gets in the copy; None: left out."""
    if name == "ours":
        return None  # the shipped file: not a rival of the candidate here (the selection rule compares it apart)
    if name == f"{candidate}-a0":
        return None  # the same controller as ours-a0
    return "ours" if name == candidate else name


def copy_run(summary_file: Path, configs_file: Path, run_file: Path, candidate: str, dest: Path) -> None:
    """One evaluation (its summary, configs.csv and run.json) renamed into ``dest``, under the same file names."""
    summary = json.loads(summary_file.read_text())
    if not any(candidate in algs for algs in summary.values()):
        sys.exit(f"error: {summary_file} has no algorithm '{candidate}'; accepted: "
                 f"{', '.join(sorted(next(iter(summary.values()))))}")
    out = {}
    for scenario, algs in summary.items():
        out[scenario] = {}
        for name, values in algs.items():
            new = rename(name, candidate)
            if new is None:
                continue
            values = dict(values)
            if isinstance(values.get("paired"), dict):
                values["paired"] = {("shipped" if k == "ours" else k): v for k, v in values["paired"].items()
                                    if k != f"{candidate}-a0"}
            out[scenario][new] = values
    dest.mkdir(parents=True, exist_ok=True)
    (dest / summary_file.name).write_text(json.dumps(out, indent=1))
    with configs_file.open() as f:
        reader = csv.DictReader(f)
        fields, rows = reader.fieldnames, list(reader)
    with (dest / configs_file.name).open("w", newline="") as f:
        writer = csv.DictWriter(f, fields)
        writer.writeheader()
        for row in rows:
            new = rename(row["algorithm"], candidate)
            if new is not None:
                writer.writerow({**row, "algorithm": new})
    run = json.loads(run_file.read_text())
    run["algorithms"] = {new: v for k, v in run["algorithms"].items() if (new := rename(k, candidate)) is not None}
    (dest / run_file.name).write_text(json.dumps(run, indent=1))


def copy(src: Path, candidate: str, dest: Path) -> list[str]:
    """Write the renamed copies of every seed's files, and of the longer-window walk-break runs beside them
    (``walk-break_<W>s_seed<N>/``), into ``dest``; returns what was written."""
    written = []
    for summary_file in sorted(src.glob("summary_seed*.json")):
        seed = summary_file.stem.removeprefix("summary_seed")
        copy_run(summary_file, src / f"configs_seed{seed}.csv", src / f"run_seed{seed}.json", candidate, dest)
        written.append(f"seed {seed}")
    if not written:
        sys.exit(f"error: no summary_seed<N>.json in {src}; accepted: a folder of evaluations as results/heldout/")
    for window in sorted(src.glob("walk-break_*s_seed*")):
        copy_run(window / "summary.json", window / "configs.csv", window / "run.json", candidate, dest / window.name)
        written.append(window.name)
    return written


if __name__ == "__main__":
    if len(sys.argv) != 4:
        sys.exit("usage: as_ours.py SRC_FOLDER CANDIDATE DEST_FOLDER")
    print("\n".join(copy(Path(sys.argv[1]), sys.argv[2], Path(sys.argv[3]))))
