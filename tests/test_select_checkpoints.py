"""benchmarks/select_checkpoints.py, run as its users run it: a run's checkpoints exported behind the shipped gate and
screened beside DPC, the crouch and the gated crouch; each ratio is the candidate's value over the lowest rival's in
the evaluation it wrote; bad input is one line and exit 2."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

from g1fall.bench.detector import GATE_FILE

SCRIPT = str(Path(__file__).resolve().parent.parent / "benchmarks" / "select_checkpoints.py")


def _run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, SCRIPT, *args], capture_output=True, text=True)


def test_a_screen_of_two_checkpoints_behind_the_gate(tiny_runs, tmp_path):
    run, out = tiny_runs["push"], tmp_path / "screen"
    done = _run(str(run), "--steps", "256,512", "--seeds", "3", "--every", "100", "--workers", "1", "--out", str(out),
                "--hold-gate", str(GATE_FILE))
    assert done.returncode == 0, done.stderr
    table = json.loads((out / "selection.json").read_text())
    names = [f"{run.name}_256", f"{run.name}_512"]
    assert sorted(table) == names
    summary = json.loads((out / "seed3" / "summary.json").read_text())
    rivals = ("dpc", "crouch", f"{names[0]}-a0")  # the first checkpoint's a = 0 controller, behind the same gate
    assert set(summary) == {"stance-push", "walk-push", "walk-break"}
    for name in names:
        ratios = table[name]["3"]
        for scenario, algs in summary.items():
            assert set(rivals) | {name} <= set(algs)
            for metric, short in (("contact_force", "CF"), ("motion_energy", "E")):
                best = min(algs[a][metric] for a in rivals)
                assert ratios[f"{scenario} {short}"] == algs[name][metric] / best
        assert ratios["worst"] == max(v for k, v in ratios.items() if k.endswith((" CF", " E")))
        assert ratios["walk-break falls"] == summary["walk-break"][name]["fall_rate"]
    text = (out / "selection.md").read_text()
    assert "--steps 256,512" in text and all(f"| {name} | 3 |" in text for name in names)


def test_bad_input_is_one_line_and_exit_2(tiny_runs, tmp_path):
    run = str(tiny_runs["push"])
    for args, words in (((run, "--steps", "999"), "no checkpoint at 999 steps"),
                        ((run, "--seeds", "3,x"), "bad --seeds '3,x'"),
                        (("--candidate", "shipped"), "bad --candidate 'shipped'"),
                        ((run, "--every", "0"), "bad --every 0"),
                        ((), "nothing to select"),
                        (("--resume",), "--resume needs the --out folder")):
        done = _run(*args, "--out", str(tmp_path / "x")) if args != ("--resume",) else _run(*args)
        assert done.returncode == 2, (args, done.stderr)
        assert done.stderr.count("\n") == 1 and words in done.stderr and "Traceback" not in done.stderr, done.stderr
