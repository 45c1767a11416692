"""benchmarks/progress_rate.py: per-window training throughput from a run's progress CSV (plain or gzipped)."""

from __future__ import annotations

import csv
import gzip
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "benchmarks"))
import progress_rate  # noqa: E402


def _rows(stall_at: int) -> list[dict]:
    """40 iterations of 4096 steps at 2 s each, one of them taking 40 s."""
    rows, t = [], 0.0
    for i in range(1, 41):
        t += 40.0 if i == stall_at else 2.0
        rows.append({"time/total_timesteps": str(4096 * i), "time/time_elapsed": str(t), "train/loss": ""})
    return rows


def test_window_rates_find_the_stall_that_sb3s_cumulative_fps_spreads_over_the_run():
    rates = progress_rate.window_rates(_rows(stall_at=30), window=4)
    assert [s for s, _ in rates][:3] == [4096, 4096 * 3, 4096 * 5]  # windows of 4 iterations, half overlapping
    fast = [r for s, r in rates if s + 4 * 4096 < 4096 * 29 or s > 4096 * 30]
    assert fast and all(r == pytest.approx(2048.0) for r in fast)
    slow = [r for s, r in rates if 4096 * 26 <= s < 4096 * 30]
    assert slow and max(slow) == pytest.approx(4 * 4096 / 46.0)


def test_the_command_reads_gzipped_copies_and_rejects_a_folder_without_logs(tmp_path):
    with gzip.open(tmp_path / "progress_0.csv.gz", "wt", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(_rows(30)[0]))
        writer.writeheader()
        writer.writerows(_rows(30))
    script = str(ROOT / "benchmarks" / "progress_rate.py")
    out = subprocess.run([sys.executable, script, str(tmp_path), "--window", "4"], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert "max 2,048" in out.stdout and "below half the median: 0.11M (356)" in out.stdout
    empty = tmp_path / "empty"
    empty.mkdir()
    bad = subprocess.run([sys.executable, script, str(empty)], capture_output=True, text=True)
    assert bad.returncode == 2 and bad.stderr.count("\n") == 1 and "no progress_*.csv" in bad.stderr
