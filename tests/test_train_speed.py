"""benchmarks/train_speed.py, run as its users run it, its two cheapest parts: raw mj_step/s and the training env's
steps/s in one process, this tree's and, through benchmarks/git_ref.py, the committed HEAD's from a temporary
worktree (what keeps the tools running as the training code they time changes)."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

SCRIPT = str(Path(__file__).resolve().parent.parent / "benchmarks" / "train_speed.py")


def _run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, SCRIPT, *args], capture_output=True, text=True)


def test_raw_and_env_rates_here_and_at_another_commit():
    done = _run("--skip", "raw,vec,learner,ppo,breakdown", "--old-ref", "HEAD")
    assert done.returncode == 0, done.stderr
    raw, env, old = done.stdout.splitlines()
    assert re.fullmatch(r"G1Fall-v0 at HEAD: [\d,]+ env steps/s; mj_step \d+% of the time; Python around it \d+ µs per "
                        r"env step -> this tree x[\d.]+", old), old
    raw_rate = float(re.match(r"raw mj_step/s, 1 process: ([\d,]+) -> 50 Hz ceiling", raw)[1].replace(",", ""))
    env_rate = float(re.match(r"G1Fall-v0, one process, random actions: ([\d,]+) env steps/s", env)[1].replace(",", ""))
    assert raw_rate > 0 and env_rate > 0  # rates vary with the machine's load: the format and the run are the test


def test_bad_input_is_one_line_and_exit_2():
    done = _run("--skip", "raw,gpu")
    assert done.returncode == 2 and done.stderr.count("\n") == 1 and "bad --skip 'raw,gpu'" in done.stderr, done.stderr
