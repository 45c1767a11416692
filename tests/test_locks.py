"""One writer per folder, and no write before a refusal.

Every command that writes a folder (evaluate --out, deploy-sim --out, train, tune's study folder, report --out)
locks it for its life (``fcntl.flock`` on ``.g1fall.lock`` inside it): a second g1fall process gets one line
naming the folder, exit 2, and writes nothing; the lock dies with its process, ``kill -9`` included. A refused
``evaluate --resume`` leaves the folder as it was (its policies/ too).
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from g1fall_cli.main import app
from typer.testing import CliRunner

from g1fall.sim.files import LOCK_FILE, FolderInUse, lock_folder

REPO = Path(__file__).resolve().parents[1]
CLI = [sys.executable, "-c", "from g1fall_cli.main import main; main()"]
TINY_GRID = ["--scenario", "stance-push", "--forces", "350", "--directions", "0", "--bodies", "torso",
             "--rollouts", "1", "--workers", "1"]
runner = CliRunner()


def hold(folder: Path) -> subprocess.Popen:
    """Another process holding ``folder``'s lock until it is killed."""
    proc = subprocess.Popen([sys.executable, "-c", "import sys, time; from pathlib import Path; "
                             "from g1fall.sim.files import lock_folder; lock_folder(Path(sys.argv[1])); "
                             "print('held', flush=True); time.sleep(600)", str(folder)],
                            stdout=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == "held"
    return proc


def files_in(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def test_a_lock_is_one_process_s_until_it_ends_even_by_kill_9(tmp_path):
    folder = tmp_path / "out"
    proc = hold(folder)
    try:
        with pytest.raises(FolderInUse) as err:
            lock_folder(folder)
        message = str(err.value)
        assert f"'{folder}' is in use by another g1fall process (pid {proc.pid})" in message
        assert "\n" not in message
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    with lock_folder(folder) as lock:  # the kernel dropped the dead process's lock
        with lock_folder(folder) as again:  # taken again in one process: counted, not refused
            assert again is lock
        assert (folder / LOCK_FILE).read_text().strip() == str(os.getpid())
    assert not (folder / LOCK_FILE).exists()  # removed on release


def test_a_refused_lock_makes_no_folder_and_a_new_empty_one_is_not_left(tmp_path):
    with lock_folder(tmp_path / "new" / "deep"):
        assert (tmp_path / "new" / "deep").is_dir()
    assert not (tmp_path / "new" / "deep").exists()


@pytest.fixture
def held(tmp_path):
    procs = []

    def start(folder: Path) -> Path:
        procs.append(hold(folder))
        return folder

    yield start
    for proc in procs:
        proc.kill()
        proc.wait()


def _refused(result, folder: Path) -> None:
    assert result.exit_code == 2, result.output
    lines = result.output.strip().splitlines()
    assert len(lines) == 1 and f"'{folder}' is in use by another g1fall process" in lines[0], result.output


def test_every_command_that_writes_a_folder_refuses_one_in_use_and_writes_nothing(held, tmp_path):
    out = held(tmp_path / "ev")
    result = runner.invoke(app, ["evaluate", "-a", "baseline", *TINY_GRID, "--out", str(out)])
    _refused(result, out)
    assert files_in(out) == {LOCK_FILE: files_in(out)[LOCK_FILE]}  # the holder's lock file alone
    dep = held(tmp_path / "dep")
    _refused(runner.invoke(app, ["deploy-sim", "-a", "dpc", "--rollouts", "1", "--out", str(dep)]), dep)
    assert set(files_in(dep)) == {LOCK_FILE}
    run = tmp_path / "run"
    run.mkdir()
    (run / "config.yml").write_text((REPO / "hyperparams" / "ppo.yml").read_text())
    held(run)
    before = files_in(run)
    _refused(runner.invoke(app, ["train", "--resume", str(run)]), run)
    assert files_in(run) == before
    study = held(tmp_path / "study")
    _refused(runner.invoke(app, ["tune", "--trials", "1", "--log-dir", str(study)]), study)
    assert set(files_in(study)) == {LOCK_FILE}
    figures = held(tmp_path / "figures")
    _refused(runner.invoke(app, ["report", str(tmp_path), "--out", str(figures)]), figures)
    assert set(files_in(figures)) == {LOCK_FILE}


def test_two_evaluations_into_one_folder(tmp_path):
    """A running evaluate holds its --out: a second one, started meanwhile, is refused in one line and leaves
    the first's files as they are; the first finishes as if alone."""
    out = tmp_path / "ev"
    first = subprocess.Popen([*CLI, "evaluate", "-a", "baseline", "-a", "dpc", *TINY_GRID, "--rollouts", "2",
                              "--out", str(out)], cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    while not (out / LOCK_FILE).exists() and first.poll() is None and time.monotonic() < deadline:
        time.sleep(0.05)
    assert first.poll() is None, first.communicate()
    second = subprocess.run([*CLI, "evaluate", "-a", "baseline", *TINY_GRID, "--out", str(out)], cwd=REPO,
                            capture_output=True, text=True)
    stdout, stderr = first.communicate(timeout=300)
    assert first.returncode == 0, stderr
    assert second.returncode == 2 and second.stdout == "", second.stdout
    assert len(second.stderr.strip().splitlines()) == 1 and f"'{out}' is in use" in second.stderr, second.stderr
    import json

    run = json.loads((out / "run.json").read_text())
    assert set(run["algorithms"]) == {"baseline", "dpc"} and run["n_rollouts"] == {"stance-push": 2}
    assert not (out / LOCK_FILE).exists()


def test_a_refused_resume_leaves_the_folder_as_it_was(tiny_runs, tmp_path):
    """evaluate --resume -a mine=RUN2 into a folder made with -a mine=RUN is refused before policies/mine.onnx
    is touched; --replace with another grid is refused before the results it would replace are deleted."""
    out = tmp_path / "ev"
    result = runner.invoke(app, ["evaluate", "-a", f"mine={tiny_runs['push']}", *TINY_GRID, "--out", str(out)])
    assert result.exit_code == 0, result.output
    before = files_in(out)
    assert "policies/mine.onnx" in before and any(k.endswith("mine.npz") for k in before)
    result = runner.invoke(app, ["evaluate", "--resume", "-a", f"mine={tiny_runs['fault']}", *TINY_GRID,
                                 "--out", str(out)])
    assert result.exit_code == 2 and "--resume with different settings" in result.output, result.output
    assert files_in(out) == before
    other_grid = [*TINY_GRID[:3], "450", *TINY_GRID[4:]]
    result = runner.invoke(app, ["evaluate", "--resume", "--replace", "mine", "-a", f"mine={tiny_runs['fault']}",
                                 *other_grid, "--out", str(out)])
    assert result.exit_code == 2 and "--resume with different settings" in result.output, result.output
    assert files_in(out) == before
    result = runner.invoke(app, ["evaluate", "--resume", "--replace", "mine", "-a", f"mine={tiny_runs['fault']}",
                                 *TINY_GRID, "--out", str(out)])
    assert result.exit_code == 0, result.output
    after = files_in(out)
    assert after["policies/mine.onnx"] != before["policies/mine.onnx"] and LOCK_FILE not in after
