"""benchmarks/learned_share.py, run as its users run it: the share of window ticks a gated policy's network acts
in, from each rollout's recorded trigger_time, equal to its hand-computed value on a small folder."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np

SCRIPT = str(Path(__file__).resolve().parent.parent / "benchmarks" / "learned_share.py")


def _run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, SCRIPT, *args], capture_output=True, text=True)


def test_shares_equal_their_hand_computed_values(tmp_path):
    (tmp_path / "run.json").write_text(json.dumps({"window": 3.0}))
    # walk-break: from the event, from 1.5 s (half the window), never; and a config taken from 0.6 s
    for config, times in (("a", [0.0, 1.5, np.nan]), ("b", [0.6])):
        folder = tmp_path / "raw" / "walk-break" / config
        folder.mkdir(parents=True)
        np.savez(folder / "ours.npz", trigger_time=np.array(times))
    push = tmp_path / "raw" / "stance-push" / "c"
    push.mkdir(parents=True)
    np.savez(push / "ours.npz", trigger_time=np.zeros(2))
    np.savez(push / "dpc.npz", trigger_time=np.full(2, np.nan))  # another algorithm's file is not read
    done = _run(str(tmp_path))
    assert done.returncode == 0, done.stderr
    rows = {m[0]: m[1:] for m in re.findall(r"^\| ([\w-]+) \| (\d+) \| (\d+) \| ([\d.]+) % \| ([\d.]+) % \| "
                                            r"([\d.]+) % \|$", done.stdout, re.M)}
    assert rows["stance-push"] == ("1", "2", "100.0", "0.0", "100.0")
    # (1 + 0.5 + 0 + 0.8) / 4 = 57.5 % of the ticks; 1 of 4 never; 1 of 4 from the event
    assert rows["walk-break"] == ("2", "4", "57.5", "25.0", "25.0")


def test_a_folder_without_raw_files_is_one_line_and_exit_2(tmp_path):
    done = _run(str(tmp_path))
    assert done.returncode == 2 and done.stderr.count("\n") == 1 and "no raw/ folder" in done.stderr, done.stderr
