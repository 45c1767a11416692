"""The command line: bad input is one line on stderr with exit code 2; a small run prints the table."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
import typer
from g1fall_cli.main import LineProgress, OneLineErrors, app
from typer.testing import CliRunner

from g1fall.sim import assets

runner = CliRunner()


def call(*args):
    return runner.invoke(app, ["evaluate", *args])


@pytest.mark.parametrize(
    "args, expected",
    [
        (["--scenario", "fly"], "unknown scenario 'fly'; accepted: stance-push, walk-push, walk-break, all"),
        (["-a", "pid"], "unknown algorithm 'pid'; accepted: baseline, ztc, dpc, crouch, paper, ours, NAME=PATH"),
        (["--bodies", "knee"], "unknown body 'knee'; accepted: head, torso, pelvis"),
        (["--scenario", "walk-break", "--broken", "left_wrist"], "unknown actuator 'left_wrist'; accepted: left_hip_pitch"),
        (["--rollouts", "0"], "bad --rollouts 0; accepted: an integer >= 1"),
        (["--forces", "lots"], "bad forces 'lots'"),
        (["--out", "/proc/g1fall-cannot-write"], "cannot write to output folder '/proc/g1fall-cannot-write'"),
        (["--push-profile", "ramp"], "unknown push profile 'ramp'; accepted: constant, half-sine"),
        (["--push-duration", "0"], "bad push duration 0 s; accepted: 0 < duration <= 2"),
        (["--push-duration", "3"], "bad push duration 3 s; accepted: 0 < duration <= 2"),
        (["--friction", "0"], "bad friction 0.0; accepted: 0 < value <= 5"),
        (["--motor-strength", "-1"], "bad motor-strength -1.0; accepted: 0 < value <= 5"),
        (["--latency-ms", "nan"], "bad latency-ms nan; accepted: 0 <= value <= 200"),
        (["--gain-scale", "x"], "bad gain-scale 'x'"),
        (["--robustness", "--friction", "0.4"], "--robustness runs its own physics shifts"),
    ],
)
def test_bad_input_is_one_line_exit_2(args, expected):
    result = call(*args)
    assert result.exit_code == 2, result.output
    text = " ".join(result.output.split())
    assert expected in text
    assert "Traceback" not in result.output


def test_an_abort_is_one_line_not_a_traceback():
    """EOF at a prompt makes typer raise its Abort, which typer 0.2x no longer keeps in its click module."""
    tool = typer.Typer(cls=OneLineErrors)

    @tool.command()
    def ask() -> None:
        raise EOFError

    @tool.command()
    def other() -> None:
        pass

    result = runner.invoke(tool, ["ask"])
    assert (result.exit_code, result.output.strip()) == (1, "aborted")


def test_a_closed_pipe_ends_quietly():
    """`g1fall --help | head -1`: the reader is gone before the help is written; no traceback."""
    read_end, write_end = os.pipe()
    os.close(read_end)
    try:
        done = subprocess.run([sys.executable, "-c", "from g1fall_cli.main import main; main()", "--help"],
                              stdout=write_end, stderr=subprocess.PIPE, text=True, timeout=120)
    finally:
        os.close(write_end)
    assert done.returncode == 1
    assert done.stderr == ""


def test_missing_walker_package_says_how_to_install(monkeypatch):
    monkeypatch.setattr(assets, "WALKER_PACKAGE", "holosoma_inference_not_installed")
    result = call("--rollouts", "1")
    assert result.exit_code == 2
    assert "pip install --no-deps holosoma-inference==0.1.3" in " ".join(result.output.split())


def test_small_evaluation_prints_table_and_writes_files(tmp_path):
    out = tmp_path / "ev"
    result = call("--rollouts", "1", "--directions", "90", "--bodies", "head", "--forces", "550",
                  "--workers", "1", "--out", str(out))
    assert result.exit_code == 0, result.output
    assert all(a in result.output for a in ("dpc", "ztc", "baseline", "crouch", "ours"))
    summary = json.loads((out / "summary.json").read_text())
    # the default: the built-ins and ours-a0, the crouch behind the shipped file's hold gate (and the paper's
    # method where g1fall has its file, without an a = 0 controller of its own: that is DPC, tests/test_paper_builtin.py)
    paper = {"paper"} if assets.paper_policy_file().is_file() else set()
    assert set(summary["stance-push"]) == {"baseline", "ztc", "dpc", "crouch", "ours", "ours-a0"} | paper
    for entry in summary["stance-push"].values():
        assert set(entry) >= {"contact_force", "motion_energy", "actuation_impulse", "fall_rate", "inverted_rate",
                              "n_rollouts"}
        assert entry["n_rollouts"] == 1
    assert (out / "metrics.csv").is_file()
    assert (out / "raw" / "stance-push" / "550N_90deg_head" / "dpc.npz").is_file()
    # no terminal here (as under nohup): progress comes as lines, not as a bar drawn once at the end
    assert "configs: 1 / 1 (100%)" in result.output


def test_line_progress_prints_a_line_per_interval_and_at_the_end(capsys):
    """The first unit done gives the first measured estimate; then a line per interval and one at the end."""
    lines = LineProgress(every=3600)
    with lines:
        task = lines.add_task("configs", total=3)
        for _ in range(3):
            lines.advance(task)
    assert capsys.readouterr().out.splitlines() == ["configs: 1 / 3 (33%), 0.0 min elapsed, ~0.0 min left",
                                                    "configs: 3 / 3 (100%), 0.0 min elapsed, ~0.0 min left"]
    lines = LineProgress(every=0)
    task = lines.add_task("trials", total=4)
    lines.advance(task)
    first = capsys.readouterr().out.strip()
    assert first.startswith("trials: 1 / 4 (25%), ") and first.endswith(" min left")


def test_ctrl_c_in_a_parallel_evaluation_prints_only_the_promised_line(tmp_path):
    import os
    import signal
    import subprocess
    import sys
    import time

    out = tmp_path / "ev"
    proc = subprocess.Popen(
        [sys.executable, "-c", "from g1fall_cli.main import main; main()", "evaluate", "-a", "ztc", "--forces", "550",
         "--directions", "0,45,90,135,180,225,270,315", "--bodies", "torso", "--rollouts", "40", "--workers", "2", "--out", str(out)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    deadline = time.monotonic() + 60
    while not (out / "run.json").is_file() and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.1)
    children = Path(f"/proc/{proc.pid}/task/{proc.pid}/children")
    while children.is_file() and len(children.read_text().split()) < 2 and time.monotonic() < deadline:
        time.sleep(0.1)
    time.sleep(3.0)  # the workers are starting or running (320 rollouts: ~1 min of work, far from done)
    assert proc.poll() is None, "the evaluation ended before the Ctrl-C"
    os.killpg(proc.pid, signal.SIGINT)  # what a Ctrl-C in the terminal does: the whole process group
    _, stderr = proc.communicate(timeout=60)
    lines = [line for line in stderr.splitlines() if line.strip()]
    assert proc.returncode == 130, stderr
    assert len(lines) == 1 and lines[0].startswith("interrupted: finished configs are kept"), stderr
