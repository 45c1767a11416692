"""results/pick.py, the long runs' selection rule, on a small fixture: only steps >= --first with a model count, the
lowest score wins, a tie goes to the later step, a snapshot's exported candidate counts where its checkpoint is gone,
and a folder without eval.csv is one line and exit 2."""

from __future__ import annotations

import csv
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PICK = ROOT / "results" / "pick.py"


def _run_folder(tmp_path: Path, scores: dict[int, float], models: list[int]) -> Path:
    run = tmp_path / "run"
    (run / "checkpoints").mkdir(parents=True)
    with open(run / "eval.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["timesteps", "contact_force", "motion_energy", "actuation_impulse", "fall_rate",
                    "score_vs_scripted"])
        for step, score in scores.items():
            w.writerow([step, 60.0, 4.0, 0.1, 1.0, score])
    for step in models:
        (run / "checkpoints" / f"model_{step}_steps.zip").write_bytes(b"")
    return run


def _pick(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(PICK), *args], capture_output=True, text=True)


def test_lowest_score_from_first_with_a_model_tie_to_later(tmp_path):
    # 1000 is lowest but before --first; 3000 has no model; 2000 and 5000 tie, the later wins
    run = _run_folder(tmp_path, {1000: 0.5, 2000: 0.9, 3000: 0.7, 4000: 1.0, 5000: 0.9}, [1000, 2000, 4000, 5000])
    assert _pick(str(run), "--first", "2000").stdout.strip() == "5000"
    assert _pick(str(run), "--first", "1000").stdout.strip() == "1000"
    table = _pick(str(run), "--first", "2000", "--table").stdout
    assert "| 5,000 **(pick)** | 0.9000 |" in table and "3,000" not in table and "1,000" not in table


def test_a_snapshot_candidate_counts_where_its_checkpoint_is_gone(tmp_path):
    run = _run_folder(tmp_path, {2000: 0.9, 3000: 0.7, 4000: 1.0}, [4000])
    snap = tmp_path / "snap"
    snap.mkdir()
    (snap / "candidate_3000.onnx").write_bytes(b"")
    assert _pick(str(run), "--first", "2000").stdout.strip() == "4000"
    assert _pick(str(run), "--first", "2000", "--also", str(snap)).stdout.strip() == "3000"


def test_no_candidate_yet_prints_nothing_and_no_eval_csv_is_one_line(tmp_path):
    run = _run_folder(tmp_path, {1000: 0.5}, [1000])
    done = _pick(str(run), "--first", "2000")
    assert done.returncode == 0 and done.stdout.strip() == ""
    bad = _pick(str(tmp_path / "nothing"), "--first", "2000")
    assert bad.returncode == 2 and bad.stderr.strip().count("\n") == 0 and "no eval.csv" in bad.stderr
