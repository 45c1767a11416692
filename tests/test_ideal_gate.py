"""benchmarks/ideal_gate.py: the perfect-predictor bound keeps the walker where it stands and the fall controller
where it falls, and its shares count ties as not beaten."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "benchmarks"))
import ideal_gate  # noqa: E402


def _rollout(walker_falls: bool) -> dict[str, tuple[float, float, float]]:
    """(fell, contact force, motion energy) per label of one made-up rollout."""
    return {"baseline": (float(walker_falls), 90.0 if walker_falls else 20.0, 2.5 if walker_falls else 0.4),
            "ztc": (1.0, 130.0, 2.4), "dpc": (1.0, 75.0, 4.0), "crouch": (1.0, 80.0, 2.1), "ours": (1.0, 55.0, 1.7)}


def test_ideal_keeps_the_walkers_rollout_where_it_stands_and_the_controllers_where_it_falls():
    stands, falls = ideal_gate.ideal(_rollout(False)), ideal_gate.ideal(_rollout(True))
    for name in ideal_gate.FALL_CONTROLLERS:
        assert stands[f"{name}@ideal"] == (0.0, 20.0, 0.4)  # the walker's: no fall handed to anyone
        assert falls[f"{name}@ideal"] == _rollout(True)[name]  # X at the event
    assert stands["ours"] == (1.0, 55.0, 1.7)  # the oracle entries themselves are untouched


def test_shares_count_a_tie_as_not_beaten_but_not_as_strictly_lowest():
    per_config = {"ours@ideal": np.array([[0, 20.0, 0.4], [1, 55.0, 1.7], [1, 60.0, 2.0]]),
                  "crouch@ideal": np.array([[0, 20.0, 0.4], [1, 80.0, 2.1], [1, 50.0, 1.9]])}
    assert ideal_gate.shares(per_config, ["crouch@ideal"], 1) == (2 / 3, 1 / 3)  # tie, win, loss
    assert ideal_gate.shares(per_config, ["crouch@ideal"], 2) == (2 / 3, 1 / 3)


def test_bad_input_is_one_line_and_exit_2():
    for argv in (["--scenarios", "stance"], ["--seeds", "7,x"], ["--every", "0"]):
        done = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "ideal_gate.py"), *argv],
                              capture_output=True, text=True, cwd=ROOT)
        assert done.returncode == 2, argv
        assert len(done.stderr.strip().splitlines()) == 1 and "accepted" in done.stderr, done.stderr
