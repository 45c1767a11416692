"""benchmarks/train_speed.py, run as its users run it, its two cheapest parts: raw mj_step/s and the training env's
steps/s in one process (what keeps the tool running as the training code it times changes)."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

SCRIPT = str(Path(__file__).resolve().parent.parent / "benchmarks" / "train_speed.py")


def _run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, SCRIPT, *args], capture_output=True, text=True)


def test_raw_and_env_rates():
    done = _run("--skip", "raw,vec,learner,ppo,breakdown")
    assert done.returncode == 0, done.stderr
    raw, env = done.stdout.splitlines()
    raw_rate = float(re.match(r"raw mj_step/s, 1 process: ([\d,]+) -> 50 Hz ceiling", raw)[1].replace(",", ""))
    env_rate = float(re.match(r"G1Fall-v0, one process, random actions: ([\d,]+) env steps/s", env)[1].replace(",", ""))
    assert raw_rate > 0 and env_rate > 0  # rates vary with the machine's load: the format and the run are the test


def test_bad_input_is_one_line_and_exit_2():
    done = _run("--skip", "raw,gpu")
    assert done.returncode == 2 and done.stderr.count("\n") == 1 and "bad --skip 'raw,gpu'" in done.stderr, done.stderr
