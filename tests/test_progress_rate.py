"""benchmarks/progress_rate.py, run as its users run it: per-window training throughput from a run's progress CSV
(plain or gzipped), which finds a stall that SB3's cumulative fps spreads over the rest of the run."""

from __future__ import annotations

import csv
import gzip
import subprocess
import sys
from pathlib import Path

SCRIPT = str(Path(__file__).resolve().parent.parent / "benchmarks" / "progress_rate.py")


def _rows(stall_at: int) -> list[dict]:
    """40 iterations of 4096 steps at 2 s each, one of them taking 40 s."""
    rows, t = [], 0.0
    for i in range(1, 41):
        t += 40.0 if i == stall_at else 2.0
        rows.append({"time/total_timesteps": str(4096 * i), "time/time_elapsed": str(t), "train/loss": ""})
    return rows


def _write(path: Path, rows: list[dict]) -> None:
    with (gzip.open(path, "wt", newline="") if path.suffix == ".gz" else path.open("w", newline="")) as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)


def _run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, SCRIPT, *args], capture_output=True, text=True)


def test_window_rates_find_the_stall_in_plain_and_gzipped_logs(tmp_path):
    """Windows of 4 iterations, half overlapping (18 of them): every window without the stall runs at 2,048 steps/s;
    the two that hold it (from 0.11M and 0.12M steps) at 4 × 4096 / 46 s = 356."""
    plain, packed = tmp_path / "plain", tmp_path / "packed"
    plain.mkdir()
    packed.mkdir()
    _write(plain / "progress_0.csv", _rows(stall_at=30))
    _write(packed / "progress_0.csv.gz", _rows(stall_at=30))
    expected = ("18 windows; env steps/s max 2,048, p75 2,048, median 2,048, p25 2,048; below half the median: "
                "0.11M (356), 0.12M (356)")
    for folder, name in ((plain, "progress_0.csv"), (packed, "progress_0.csv.gz")):
        out = _run(str(folder), "--window", "4")
        assert out.returncode == 0, out.stderr
        assert out.stdout.strip() == f"{folder / name}: {expected}"


def test_a_folder_without_logs_and_a_bad_window_are_one_line_errors(tmp_path):
    empty = tmp_path / "empty"
    empty.mkdir()
    bad = _run(str(empty))
    assert bad.returncode == 2 and bad.stderr.count("\n") == 1 and "no progress_*.csv" in bad.stderr
    bad = _run(str(empty), "--window", "0")
    assert bad.returncode == 2 and bad.stderr.count("\n") == 1 and "bad --window 0" in bad.stderr
