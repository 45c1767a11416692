"""benchmarks/calibrate_walker.py, run as its users run it: it measures the walker's speed per command, and what it
measures is the calibration the scenarios use (g1fall.bench.scenarios.SPEED_CALIBRATION, to its 3 decimals)."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

from g1fall.bench.scenarios import SPEED_CALIBRATION

SCRIPT = str(Path(__file__).resolve().parent.parent / "benchmarks" / "calibrate_walker.py")


def _run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, SCRIPT, *args], capture_output=True, text=True)


def test_the_tool_measures_the_calibration_the_scenarios_use():
    done = _run()
    assert done.returncode == 0, done.stderr
    name, _, value = done.stdout.splitlines()[-1].partition(" = ")
    assert name == "SPEED_CALIBRATION"
    assert tuple(tuple(map(float, pair)) for pair in ast.literal_eval(value)) == SPEED_CALIBRATION


def test_bad_input_is_one_line_and_exit_2():
    for args, words in ((("--commands", "0.5,fast"), "bad --commands '0.5,fast'"),
                        (("--commands", "1.5"), "commands in [-1, 1]"), (("--seeds", "0"), "bad --seeds 0")):
        done = _run(*args)
        assert done.returncode == 2 and done.stderr.count("\n") == 1 and words in done.stderr, done.stderr
