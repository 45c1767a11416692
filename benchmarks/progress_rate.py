"""Training throughput over a run's own logs: env steps/s in windows of its ``progress_*.csv`` rows.

    python benchmarks/progress_rate.py logs/ppo/G1Fall-v0_14 logs/ppo/G1Fall-v0_17 [--window 12]
    python benchmarks/progress_rate.py RUN/progress_14106272.csv.gz   # a gzipped copy of a run's log

SB3's ``time/fps`` is the mean since the (re)start, so one stall drags it down for the rest of the run; here each
window of ``--window`` iterations gets its own rate (from ``time/total_timesteps`` and ``time/time_elapsed``),
and the run's distribution of them is printed (max, quartiles), with the windows slower than half the median
listed: on a 2-core machine those are other jobs sharing the cores (a probe, the test suite), not the run.
"""

from __future__ import annotations

import argparse
import csv
import gzip
from pathlib import Path


def window_rates(rows: list[dict], window: int) -> list[tuple[int, float]]:
    """(first step, env steps/s) of each window of ``window`` consecutive rows, windows half overlapping."""
    points = [(int(float(r["time/total_timesteps"])), float(r["time/time_elapsed"])) for r in rows
              if r.get("time/total_timesteps") and r.get("time/time_elapsed")]
    rates = []
    for i in range(0, len(points) - window, max(1, window // 2)):
        (s0, t0), (s1, t1) = points[i], points[i + window]
        rates.append((s0, (s1 - s0) / max(t1 - t0, 1.0)))  # time_elapsed has whole seconds
    return rates


def describe(path: Path, window: int) -> str:
    with (gzip.open(path, "rt") if path.suffix == ".gz" else path.open()) as f:
        rates = window_rates(list(csv.DictReader(f)), window)
    if not rates:
        return f"{path}: fewer than {window + 1} logged iterations"
    values = sorted(r for _, r in rates)
    n = len(values)
    median = values[n // 2]
    slow = [f"{s / 1e6:.2f}M ({r:,.0f})" for s, r in rates if r < median / 2]
    return (f"{path}: {n} windows; env steps/s max {values[-1]:,.0f}, p75 {values[3 * n // 4]:,.0f}, median "
            f"{median:,.0f}, p25 {values[n // 4]:,.0f}; below half the median: {', '.join(slow) or 'none'}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+", type=Path, help="run folders (logs/ppo/<env>_<n>) or progress CSV files (.csv or .csv.gz)")
    parser.add_argument("--window", type=int, default=12, help="iterations per window (default 12: ~49k steps)")
    args = parser.parse_args()
    if args.window < 1:
        parser.exit(2, f"error: bad --window {args.window}; accepted: an integer >= 1\n")
    for run in args.runs:
        files = sorted([*run.glob("progress_*.csv"), *run.glob("progress_*.csv.gz")]) if run.is_dir() else [run]
        if not files or not all(f.is_file() for f in files):
            parser.exit(2, f"error: no progress_*.csv(.gz) in {run}; accepted: a run folder of g1fall train or a progress CSV\n")
        for f in files:
            print(describe(f, args.window))


if __name__ == "__main__":
    main()
