"""benchmarks/action_smoothness.py, run as its users run it (results/lcp_path/run.sh): mean |a_t − a_{t−1}| of
policy files on the benchmark's seeded rollouts; one file under two names measures the same on the same ticks."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

from g1fall.sim.assets import shipped_policy

SCRIPT = str(Path(__file__).resolve().parent.parent / "benchmarks" / "action_smoothness.py")


def _run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, SCRIPT, *args], capture_output=True, text=True)


def test_one_file_under_two_names_measures_the_same():
    done = _run(f"ours={shipped_policy()}", f"again={shipped_policy()}", "--scenario", "walk-break")
    assert done.returncode == 0, done.stderr
    rows = dict(re.findall(r"^\| (ours|again) \| (.+) \|$", done.stdout, re.M))
    assert set(rows) == {"ours", "again"} and rows["ours"] == rows["again"]
    mean, ticks = re.fullmatch(r"([\d.]+) \(([\d,]+) ticks\)", rows["ours"]).groups()
    assert 0 < float(mean) < 2 and int(ticks.replace(",", "")) > 0  # |Δa| of actions in [-1, 1]


def test_bad_input_is_one_line_and_exit_2():
    for args, words in ((("ours",), "bad policy 'ours'"), ((f"ours={shipped_policy()}", "--scenario", "stance"),
                                                          "bad --scenario 'stance'")):
        done = _run(*args)
        assert done.returncode == 2 and done.stderr.count("\n") == 1 and words in done.stderr, done.stderr
