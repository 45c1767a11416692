"""A run folder from someone else runs no code: not its model zip (SB3 would cloudpickle its ``data`` entries), not
its statistics (an old VecNormalize ``.pkl``, an ``.npz`` with an object array). Every command that loads a run
folder (export, evaluate -a NAME=RUN, deploy-sim --policy RUN, render --policy RUN, train --resume) is run on a
crafted folder whose every serialized entry would create a marker file when unpickled: nothing runs, and an
old-format folder is refused in one line naming --trust-pickle, exit 2, before anything is written.
"""

from __future__ import annotations

import base64
import json
import pickle
import shutil
import zipfile
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from g1fall_cli.main import app
from typer.testing import CliRunner

from g1fall.bench.controllers import PolicyError
from g1fall.learn.env import env_spaces
from g1fall.learn.export import load_run
from g1fall.learn.runs import Statistics, checkpoints, load_statistics, run_files

runner = CliRunner()
TINY_GRID = ["--scenario", "stance-push", "--forces", "350", "--directions", "0", "--bodies", "torso",
             "--rollouts", "1", "--workers", "1"]


class Payload:
    """Unpickled, it creates ``marker`` (``open(marker, "w")``): what a hostile file would do instead."""

    def __init__(self, marker: Path):
        self.marker = str(marker)

    def __reduce__(self):
        return (open, (self.marker, "w"))


def payload(marker: Path) -> bytes:
    data = pickle.dumps(Payload(marker))
    assert b"Payload" not in data  # the file needs nothing of this test to run: only builtins.open
    return data


def craft_zip(model_zip: Path, marker: Path) -> None:
    """``model_zip`` with every ``:serialized:`` entry of its ``data`` (policy class, spaces, schedules, ...)
    replaced by the payload; weights and plain values unchanged."""
    evil = base64.b64encode(payload(marker)).decode()
    src = model_zip.read_bytes()
    tmp = model_zip.with_suffix(".crafted")
    with zipfile.ZipFile(model_zip) as z, zipfile.ZipFile(tmp, "w") as out:
        for item in z.infolist():
            body = z.read(item.filename)
            if item.filename == "data":
                data = json.loads(body)
                hits = [k for k, v in data.items() if isinstance(v, dict) and ":serialized:" in v]
                assert {"policy_class", "observation_space", "action_space", "lr_schedule"} <= set(hits)
                for k in hits:
                    data[k][":serialized:"] = evil
                body = json.dumps(data).encode()
            out.writestr(item, body)
    tmp.replace(model_zip)
    assert model_zip.read_bytes() != src


class _Spaces(gym.Env):
    """An env with the training env's spaces and nothing else: enough for a VecNormalize to pickle."""

    def __init__(self):
        from g1fall.contract import Actuation

        self.observation_space, self.action_space = env_spaces(Actuation())


def old_pickle(stats: Statistics) -> bytes:
    """``stats`` as the VecNormalize pickle g1fall wrote before the .npz (``VecNormalize.save``)."""
    from stable_baselines3.common.vec_env import DummyVecEnv

    return pickle.dumps(stats.vecnormalize(DummyVecEnv([_Spaces])))


@pytest.fixture(scope="module")
def runs(tiny_runs, tmp_path_factory) -> dict[str, Path]:
    """``new``: a tiny run whose every model zip carries the payload (statistics as .npz); ``old``: the same with
    its statistics as payload pickles (.pkl, no .npz), as a hostile folder "from before the .npz" would be;
    ``legacy``: the same run with honest old pickles. ``marker`` is what a payload would create."""
    base = tmp_path_factory.mktemp("untrusted")
    marker = base / "PAYLOAD_RAN"
    new, old, legacy = base / "new", base / "old", base / "legacy"
    for folder in (new, old, legacy):
        shutil.copytree(tiny_runs["push"], folder)
    for z in [*new.rglob("*.zip"), *old.rglob("*.zip")]:
        craft_zip(z, marker)
    for npz in sorted(old.rglob("*vecnormalize*.npz")):
        npz.with_suffix(".pkl").write_bytes(payload(marker))
        npz.unlink()
    for npz in sorted(legacy.rglob("*vecnormalize*.npz")):
        npz.with_suffix(".pkl").write_bytes(old_pickle(load_statistics(npz)))
        npz.unlink()
    return {"new": new, "old": old, "legacy": legacy, "marker": marker}


def test_the_payloads_are_live(runs, tmp_path):
    """The test can fail: unpickled, the crafted files run their payload, and SB3's own loader does unpickle the
    zip's entries."""
    from g1fall.learn.algo import FallPPO

    marker = runs["marker"]
    pickle.loads((runs["old"] / "vecnormalize.pkl").read_bytes())
    assert marker.is_file()
    marker.unlink()
    with pytest.raises(Exception):  # noqa: B017 - whatever fails after the payload ran
        FallPPO.load(runs["new"] / "final_model.zip", device="cpu")
    assert marker.is_file()
    marker.unlink()


def _one_line_refusal(result, folder: Path) -> None:
    assert result.exit_code == 2, result.output
    lines = result.output.strip().splitlines()
    assert len(lines) == 1 and "--trust-pickle" in lines[0] and str(folder) in lines[0], result.output
    assert "Traceback" not in result.output


def test_an_old_format_folder_is_refused_by_every_command_and_runs_nothing(runs, tmp_path):
    old, marker = runs["old"], runs["marker"]
    before = {p: p.read_bytes() for p in old.rglob("*") if p.is_file()}
    commands = {
        "export": (["export", str(old), "--onnx", str(tmp_path / "x.onnx")], tmp_path / "x.onnx"),
        "evaluate": (["evaluate", "-a", f"mine={old}", *TINY_GRID, "--out", str(tmp_path / "ev")], tmp_path / "ev"),
        "evaluate --policy": (["evaluate", "-a", "ours", "--policy", str(old), *TINY_GRID, "--out",
                               str(tmp_path / "ev2")], tmp_path / "ev2"),
        "deploy-sim": (["deploy-sim", "-a", "ours", "--policy", str(old), "--rollouts", "1", "--out",
                        str(tmp_path / "dep")], tmp_path / "dep"),
        "render": (["render", "-a", "ours", "--policy", str(old), "--out", str(tmp_path / "v.gif")],
                   tmp_path / "v_policies"),
        "train --resume": (["train", "--resume", str(old), "--timesteps", "768"], None),
    }
    for name, (args, output) in commands.items():
        result = runner.invoke(app, args)
        _one_line_refusal(result, old)
        assert not marker.exists(), name
        assert output is None or not output.exists(), name  # refused before anything was written
    assert {p: p.read_bytes() for p in old.rglob("*") if p.is_file()} == before  # train --resume wrote nothing
    with pytest.raises(PolicyError, match="--trust-pickle"):
        load_run(old)


def test_a_new_format_folder_with_a_crafted_zip_loads_without_running_it(runs, tmp_path):
    """The weights and the step counts are read; the zip's serialized entries never are."""
    new, marker = runs["new"], runs["marker"]
    result = runner.invoke(app, ["export", str(new), "--onnx", str(tmp_path / "x.onnx")])
    assert result.exit_code == 0, result.output
    result = runner.invoke(app, ["evaluate", "-a", f"mine={new}", "-a", "baseline", *TINY_GRID, "--out",
                                 str(tmp_path / "ev")])
    assert result.exit_code == 0, result.output
    assert (tmp_path / "ev" / "policies" / "mine.onnx").read_bytes() == (tmp_path / "x.onnx").read_bytes()
    result = runner.invoke(app, ["deploy-sim", "-a", "ours", "--policy", str(new), "--rollouts", "1", "--out",
                                 str(tmp_path / "dep")])
    assert result.exit_code == 0, result.output
    *_, (_, _, steps) = checkpoints(new)
    result = runner.invoke(app, ["train", "--resume", str(new), "--timesteps", str(steps + 128)])
    assert result.exit_code == 0, result.output
    assert checkpoints(new)[-1][2] > steps  # trained on from the crafted checkpoint
    assert not marker.exists()


def test_an_npz_holding_a_pickle_is_refused(runs, tmp_path):
    """``np.load(allow_pickle=False)``: an object array in the statistics is one line, and its pickle never runs."""
    run = tmp_path / "run"
    shutil.copytree(runs["new"], run)
    _, stats = run_files(run)
    arrays = dict(np.load(stats))
    arrays["obs.obs.mean"] = np.array([Payload(runs["marker"])], dtype=object)
    with open(stats, "wb") as f:
        np.savez(f, **arrays)
    result = runner.invoke(app, ["export", str(run), "--onnx", str(tmp_path / "x.onnx")])
    assert result.exit_code == 2 and "cannot load" in result.output and str(stats) in result.output, result.output
    assert len(result.output.strip().splitlines()) == 1 and not runs["marker"].exists()
    assert not (tmp_path / "x.onnx").exists()


def test_trust_pickle_reads_an_old_folder_of_ones_own_with_a_warning(runs, tiny_runs, tmp_path):
    """--trust-pickle: the honest old pickles give the very file the .npz do, with one warning line per file read;
    train --resume goes on from them and writes .npz from there (the paper run's resume)."""
    legacy = runs["legacy"]
    out = tmp_path / "legacy.onnx"
    result = runner.invoke(app, ["export", str(legacy), "--trust-pickle", "--onnx", str(out)])
    assert result.exit_code == 0, result.output
    warned = [line for line in result.output.splitlines() if line.startswith("warning:")]
    assert len(warned) == 1 and "--trust-pickle" in warned[0] and "vecnormalize.pkl" in warned[0], result.output
    ref = tmp_path / "ref.onnx"
    assert runner.invoke(app, ["export", str(tiny_runs["push"]), "--onnx", str(ref)]).exit_code == 0
    assert out.read_bytes() == ref.read_bytes()
    *_, (_, stats, steps) = checkpoints(legacy)
    assert stats.suffix == ".pkl"
    result = runner.invoke(app, ["train", "--resume", str(legacy), "--trust-pickle", "--timesteps", str(steps + 128)])
    assert result.exit_code == 0, result.output
    *_, (_, stats, after) = checkpoints(legacy)
    assert after > steps and stats.suffix == ".npz"
    assert (legacy / "vecnormalize.npz").is_file()
