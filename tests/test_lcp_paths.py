"""benchmarks/lcp_paths.py, run as its users run it (results/lcp_path/run.sh): the action Jacobians and the LCP
quantity of a tiny trained run on both actor paths. The history reaches the training path's actor only through
ẑ, so on [obs, z] its Jacobian is exactly 0; the deployed path, [obs, φ(history)], reads it."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

SCRIPT = str(Path(__file__).resolve().parent.parent / "benchmarks" / "lcp_paths.py")


def _run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, SCRIPT, *args], capture_output=True, text=True)


def test_both_paths_of_a_trained_checkpoint(tiny_runs):
    done = _run(str(tiny_runs["push"]), "--steps", "256", "--samples", "32")
    assert done.returncode == 0, done.stderr
    lines = done.stdout.splitlines()
    assert lines[0] == "model_256_steps.zip: 32 observations of its own rollouts at p = 1 (seed 0)"
    found = (re.fullmatch(r"\| (.+?) \| (\S+) \| (\S+) \| (\S+) \|", line) for line in lines[3:])
    rows = {m[1]: [float(x) for x in m.groups()[1:]] for m in found if m}
    assert len(rows) == 2, done.stdout
    training, deployed = rows["training: [obs, z(privileged)]"], rows["deployed: [obs, φ(history)]"]
    assert training[1] == 0.0 and deployed[1] > 0.0  # ‖∂μ/∂history‖²
    assert all(v > 0 for v in (training[0], deployed[0], training[2], deployed[2]))  # ‖∂μ/∂obs‖², LCP


def test_bad_input_is_one_line_and_exit_2(tmp_path):
    for args, words in (((str(tmp_path), "--samples", "0"), "bad --samples 0"),
                        ((str(tmp_path / "nowhere"),), "not found")):
        done = _run(*args)
        assert done.returncode == 2, done.stderr
        assert done.stderr.count("\n") == 1 and words in done.stderr, done.stderr
