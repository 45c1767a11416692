"""Training end to end on a tiny budget: run folder, resume, export, evaluate `ours`; config errors."""

import csv
import json
import shutil
import signal
import subprocess
import sys
import time

import numpy as np
import onnx
import pytest
import torch
import yaml
from g1fall_cli.main import app
from typer.testing import CliRunner

from g1fall.bench.controllers import LearnedPolicy, PolicyError
from g1fall.bench.detector import RELEASE_FILE, as_dict
from g1fall.bench.detector import load_config as load_detector_config
from g1fall.contract import Actuation
from g1fall.learn import config as config_mod
from g1fall.learn.export import controller_of_module, load_run
from g1fall.learn.runs import model_data, run_actuation

runner = CliRunner()


def tiny_yaml(tmp_path, **overrides):
    cfg = yaml.safe_load(config_mod.DEFAULT_FILE.read_text())
    block = cfg["G1Fall-v0"]
    block.update(n_envs=2, n_timesteps=512, vec_env="subproc")
    block["ppo"].update(n_steps=128, batch_size=128, n_epochs=2)
    block["train"].update(checkpoint_every=256, eval_every=100_000)
    block["env"].update(walker_bank_seconds=1.0, crouch=0.6, leg_gain_scale=0.5)  # non-defaults must travel
    block.update(overrides)
    path = tmp_path / "tiny.yml"
    path.write_text(yaml.safe_dump(cfg, sort_keys=False))
    return path


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("train")
    hp = tiny_yaml(tmp)
    result = runner.invoke(app, ["train", "--hyperparams", str(hp), "--log-dir", str(tmp / "logs"), "--seed", "1"])
    assert result.exit_code == 0, result.output
    return tmp / "logs" / "ppo" / "G1Fall-v0_1"


def test_training_writes_the_run_folder(run_dir):
    for name in ("config.yml", "command.txt", "final_model.zip", "vecnormalize.npz", "best_model.zip",
                 "best_vecnormalize.npz", "eval.csv", "progress.csv"):
        assert (run_dir / name).is_file(), name
    assert list(run_dir.glob("events.out.tfevents.*"))
    assert (run_dir / "checkpoints" / "model_512_steps.zip").is_file()
    assert (run_dir / "checkpoints" / "model_vecnormalize_512_steps.npz").is_file()
    assert not list(run_dir.rglob("*.pkl")) and not (run_dir / ".g1fall.lock").exists()  # no pickle, no lock left
    header = (run_dir / "progress.csv").read_text().splitlines()[0].split(",")
    for key in ("curriculum/p", "rewards/body_contact", "rewards/critical_contact", "train/roa_loss",
                "train/lcp_penalty", "train/adaptation_loss", "time/env_steps_per_s"):
        assert key in header, key
    evals = (run_dir / "eval.csv").read_text().splitlines()
    assert evals[0].startswith("timesteps,contact_force,motion_energy,actuation_impulse")
    resolved = config_mod.load(run_dir / "config.yml")
    assert resolved.n_envs == 2 and resolved.n_timesteps == 512


def test_resume_continues_step_count(run_dir):
    other = runner.invoke(app, ["train", "--resume", str(run_dir), "--timesteps", "768", "--seed", "2"])
    assert other.exit_code == 2 and "bad --seed 2 for --resume" in other.output  # the run was started with seed 1
    assert "the run was started with seed 1" in " ".join(other.output.split())
    result = runner.invoke(app, ["train", "--resume", str(run_dir), "--timesteps", "768"])
    assert result.exit_code == 0, result.output
    assert "seed 1" in result.output  # the run's own seed, not 0
    assert json.loads((run_dir / "run.json").read_text()) == {"seed": 1}
    rows = (run_dir / "progress_512.csv").read_text().splitlines()
    header = rows[0].split(",")
    steps = [int(float(r.split(",")[header.index("time/total_timesteps")])) for r in rows[1:] if r]
    assert steps == [768]  # continued from the 512-step checkpoint, not from 0
    assert (run_dir / "progress.csv").read_text().count("\n") == 3  # the first run's rows are kept
    assert len((run_dir / "command.txt").read_text().splitlines()) == 2


def test_resume_with_another_hyperparams_file_fine_tunes_env_settings_and_refuses_checkpoint_ones(run_dir, tmp_path):
    """--resume --hyperparams F: F's env, reward and curriculum settings apply from the checkpoint on (a fine-tune,
    recorded in config.yml); a change to what the checkpoint keeps (network, PPO, ROA, LCP, normalisation), which
    the loaded model would silently ignore, is one line and exit 2."""
    from g1fall.learn.runs import checkpoints

    run = tmp_path / "run"
    shutil.copytree(run_dir, run)
    *_, (_, _, prev) = checkpoints(run)
    own = yaml.safe_load((run / "config.yml").read_text())
    bad = json.loads(json.dumps(own))
    bad["G1Fall-v0"]["ppo"]["learning_rate"] = 3e-4
    bad["G1Fall-v0"]["policy_kwargs"]["latent_dim"] = 7
    (tmp_path / "bad.yml").write_text(yaml.safe_dump(bad, sort_keys=False))
    result = runner.invoke(app, ["train", "--resume", str(run), "--hyperparams", str(tmp_path / "bad.yml"),
                                 "--timesteps", str(prev + 128)])
    assert result.exit_code == 2, result.output
    line = " ".join(result.output.split())
    assert "with other policy_kwargs.latent_dim, ppo.learning_rate:" in line and "Traceback" not in result.output
    assert yaml.safe_load((run / "config.yml").read_text()) == own  # nothing was written
    fine = json.loads(json.dumps(own))
    fine["G1Fall-v0"]["curriculum"]["late_takeover_prob"] = 0.5
    fine["G1Fall-v0"]["reward_weights"]["torques"] = -0.01
    (tmp_path / "fine.yml").write_text(yaml.safe_dump(fine, sort_keys=False))
    result = runner.invoke(app, ["train", "--resume", str(run), "--hyperparams", str(tmp_path / "fine.yml"),
                                 "--timesteps", str(prev + 128)])
    assert result.exit_code == 0, result.output
    resolved = config_mod.load(run / "config.yml")
    assert resolved.curriculum.late_takeover_prob == 0.5 and resolved.reward_weights["torques"] == -0.01
    assert (run / f"progress_{prev}.csv").is_file()  # went on from the checkpoint


@pytest.mark.parametrize("freeze", [False, True])
def test_a_fine_tune_can_keep_the_normalisation_statistics_it_loaded(run_dir, tmp_path, freeze):
    """train.freeze_normalization: true keeps VecNormalize's observation and return statistics as loaded (a
    fine-tune on other episodes would shift the scaling under the policy); false updates them as usual."""
    from g1fall.learn.runs import checkpoints, load_statistics

    run = tmp_path / "run"
    shutil.copytree(run_dir, run)
    *_, (_, pkl, prev) = checkpoints(run)
    cfg = yaml.safe_load((run / "config.yml").read_text())
    cfg["G1Fall-v0"]["train"]["freeze_normalization"] = freeze
    cfg["G1Fall-v0"]["train"]["checkpoint_every"] = 128
    (tmp_path / "fine.yml").write_text(yaml.safe_dump(cfg, sort_keys=False))
    result = runner.invoke(app, ["train", "--resume", str(run), "--hyperparams", str(tmp_path / "fine.yml"),
                                 "--timesteps", str(prev + 256)])
    assert result.exit_code == 0, result.output
    *_, (_, after, steps) = checkpoints(run)
    assert steps > prev
    before, now = (load_statistics(p) for p in (pkl, after))
    same = all(np.array_equal(before.obs[k].mean, now.obs[k].mean) for k in before.obs)
    same = same and np.array_equal(before.ret.var, now.ret.var)
    grown = now.obs["obs"].count - before.obs["obs"].count  # 256 steps (+ the reset observations)
    assert same == freeze and (grown == 0 if freeze else grown >= 256)


def test_a_checkpoint_copied_into_a_run_of_another_seed_trains_with_that_seed(run_dir, tmp_path):
    """SB3's load reseeds with the seed saved in the checkpoint; a fine-tune replicate (the same checkpoint in a
    folder whose run.json names another seed) must train with the folder's seed: same seed, same weights; another
    seed, other weights."""
    from g1fall.learn.algo import FallPPO

    weights = {}
    for name, seed in (("a", 1), ("b", 1), ("c", 3)):
        run = tmp_path / name
        shutil.copytree(run_dir, run)
        for done in ("final_model.zip", "vecnormalize.npz"):
            (run / done).unlink()
        for late in run.glob("checkpoints/model*_768_steps*"):  # the resume test may have run first
            late.unlink()
        (run / "run.json").write_text(json.dumps({"seed": seed}))
        result = runner.invoke(app, ["train", "--resume", str(run), "--timesteps", "768"])
        assert result.exit_code == 0, result.output
        model = FallPPO.load(run / "final_model.zip", device="cpu")
        assert model.seed == seed
        weights[name] = torch.cat([p.detach().flatten() for p in model.policy.parameters()])
    assert torch.equal(weights["a"], weights["b"])
    assert not torch.equal(weights["a"], weights["c"])


def test_a_fine_tune_can_anneal_the_learning_rate_from_its_first_step(run_dir, tmp_path):
    """train.lr_final: the rate falls linearly from ppo.learning_rate at train.lr_anneal_start to lr_final at the
    run's last step (the logged train/learning_rate of each update); an anneal start at or after the last step is
    one line and exit 2."""
    import csv

    from g1fall.learn.algo import FallPPO, LinearDecay
    from g1fall.learn.runs import checkpoints

    decay = LinearDecay(1e-4, 0.0, 1000, 3000)
    assert decay(1.0) == 1e-4 and decay(1 - 1000 / 3000) == 1e-4  # constant until the start
    assert decay(1 - 2000 / 3000) == pytest.approx(0.5e-4) and decay(0.0) == 0.0
    run = tmp_path / "run"
    shutil.copytree(run_dir, run)
    *_, (_, _, prev) = checkpoints(run)
    cfg = yaml.safe_load((run / "config.yml").read_text())
    cfg["G1Fall-v0"]["train"].update(lr_final=0.0, lr_anneal_start=prev + 1024)
    (tmp_path / "late.yml").write_text(yaml.safe_dump(cfg, sort_keys=False))
    result = runner.invoke(app, ["train", "--resume", str(run), "--hyperparams", str(tmp_path / "late.yml"),
                                 "--timesteps", str(prev + 1024)])
    assert result.exit_code == 2 and "bad train.lr_anneal_start" in result.output, result.output
    cfg["G1Fall-v0"]["train"].update(lr_anneal_start=prev)
    (tmp_path / "fine.yml").write_text(yaml.safe_dump(cfg, sort_keys=False))
    result = runner.invoke(app, ["train", "--resume", str(run), "--hyperparams", str(tmp_path / "fine.yml"),
                                 "--timesteps", str(prev + 1024)])
    assert result.exit_code == 0, result.output
    assert config_mod.load(run / "config.yml").train.lr_final == 0.0
    rows = list(csv.DictReader((run / f"progress_{prev}.csv").open()))
    steps = [int(float(r["time/total_timesteps"])) for r in rows]
    # a row holds the update after the previous row's rollout, at the progress that rollout reached
    rates = [float(r["train/learning_rate"]) for r in rows[1:]]
    assert rates == pytest.approx([1e-4 * (1 - (s - prev) / 1024) for s in steps[:-1]], abs=1e-12)
    assert len(rates) == 3 and rates[0] < 1e-4
    model = FallPPO.load(run / "final_model.zip", device="cpu")  # the last update ran at lr_final
    assert [g["lr"] for g in model.policy.optimizer.param_groups] == [0.0]


def test_the_last_step_is_a_checkpoint_when_it_is_no_multiple_of_checkpoint_every(run_dir, tmp_path):
    """A selection names checkpoints by steps (``--steps``): the run's last step is written there too, the same
    weights as final_model.zip."""
    from g1fall.learn.algo import FallPPO
    from g1fall.learn.runs import checkpoints

    run = tmp_path / "run"
    shutil.copytree(run_dir, run)
    *_, (_, _, prev) = checkpoints(run)
    cfg = yaml.safe_load((run / "config.yml").read_text())
    cfg["G1Fall-v0"]["train"]["checkpoint_every"] = 100_000
    (tmp_path / "rare.yml").write_text(yaml.safe_dump(cfg, sort_keys=False))
    result = runner.invoke(app, ["train", "--resume", str(run), "--hyperparams", str(tmp_path / "rare.yml"),
                                 "--timesteps", str(prev + 256)])
    assert result.exit_code == 0, result.output
    *_, (last_zip, last_pkl, last) = checkpoints(run)
    assert last == prev + 256 and last_pkl is not None and last_pkl.is_file()
    final, checkpoint = (FallPPO.load(f, device="cpu") for f in (run / "final_model.zip", last_zip))
    for a, b in zip(final.policy.parameters(), checkpoint.policy.parameters()):
        assert torch.equal(a, b)


def test_truncated_newest_checkpoint_resumes_from_the_previous_one(run_dir, tmp_path):
    from g1fall.learn.runs import checkpoints

    run = tmp_path / "run"
    shutil.copytree(run_dir, run)
    *_, (prev_zip, _, prev), (newest_zip, newest_pkl, newest) = checkpoints(run)
    newest_zip.write_bytes(newest_zip.read_bytes()[:1000])  # what a kill during the write used to leave
    result = runner.invoke(app, ["train", "--resume", str(run), "--timesteps", str(prev + 128)])
    assert result.exit_code == 0, result.output
    warnings = [line for line in result.output.splitlines() if line.startswith("warning:")]
    assert len(warnings) == 1 and f"checkpoint at {newest} steps" in warnings[0], result.output
    assert (run / f"progress_{prev}.csv").is_file()  # went on from the previous checkpoint
    # TensorBoard shows each step once: the first run's events after the checkpoint it resumed from are purged
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    events = EventAccumulator(str(run))
    events.Reload()
    steps = [e.step for e in events.Scalars("curriculum/p")]
    assert steps == sorted(set(steps)) and max(steps) > prev, steps
    assert not list((run / "checkpoints").glob(".*.tmp"))  # the atomic writes left no temp file
    # a truncated statistics file is skipped the same way; none readable is one line
    for _z, pkl, _ in checkpoints(run):
        pkl.write_bytes(pkl.read_bytes()[:10])
    result = runner.invoke(app, ["train", "--resume", str(run), "--timesteps", str(prev + 128)])
    assert result.exit_code == 2 and "no checkpoint in" in result.output and "could be read" in result.output
    assert "Traceback" not in result.output


def test_corrupt_run_folder_files_are_one_line_errors(run_dir, tmp_path):
    run = tmp_path / "run"
    shutil.copytree(run_dir, run)
    (run / "final_model.zip").unlink()  # the best model is used
    pkl = run / "best_vecnormalize.npz"
    pkl.write_bytes(pkl.read_bytes()[:50])
    for args in (["export", str(run), "--onnx", str(tmp_path / "x.onnx")],
                 ["evaluate", "-a", "ours", "--policy", str(run), "--out", str(tmp_path / "ev")]):
        result = runner.invoke(app, args)
        assert result.exit_code == 2, result.output
        assert len(result.output.strip().splitlines()) == 1 and "cannot load" in result.output, result.output
    assert not (tmp_path / "x.onnx").exists() and not (tmp_path / "ev").exists()
    shutil.copy(run_dir / "best_vecnormalize.npz", pkl)
    (run / "config.yml").write_text("G1Fall-v0: [unclosed\n")
    result = runner.invoke(app, ["export", str(run), "--onnx", str(tmp_path / "x.onnx")])
    assert result.exit_code == 2 and "cannot read" in result.output and "config.yml" in result.output
    (run / "config.yml").write_text("- a list\n")
    result = runner.invoke(app, ["evaluate", "-a", "ours", "--policy", str(run), "--out", str(tmp_path / "ev")])
    assert result.exit_code == 2 and "expected one block of hyperparameters" in result.output
    shutil.copy(run_dir / "config.yml", run / "config.yml")
    result = runner.invoke(app, ["export", str(run), "--onnx", "/proc/g1fall-x.onnx"])
    assert result.exit_code == 2 and "cannot write '/proc/g1fall-x.onnx'" in result.output
    assert "Traceback" not in result.output


def test_export_matches_torch_and_evaluates(run_dir, tmp_path):
    onnx_file = tmp_path / "policy.onnx"
    result = runner.invoke(app, ["export", str(run_dir), "--onnx", str(onnx_file)])
    assert result.exit_code == 0, result.output
    import onnxruntime as ort

    module = load_run(run_dir)
    sess = ort.InferenceSession(str(onnx_file), providers=["CPUExecutionProvider"])
    history = np.random.default_rng(0).normal(0, 1, (4, 10, 92)).astype(np.float32)
    with torch.no_grad():
        expected = module(torch.as_tensor(history)).numpy()
    np.testing.assert_allclose(sess.run(None, {"history": history})[0], expected, atol=1e-5)
    meta = sess.get_modelmeta().custom_metadata_map
    # shorter than eval_every, the run's only evaluation was at step 0: the trained final model ships, not that one
    assert meta["model_file"] == "final_model.zip" and int(meta["num_timesteps"]) > 0
    # the action -> PD mapping travels with the policy: the run's env block, in the metadata and in both loaders
    actuation = config_mod.load(run_dir / "config.yml").env.actuation
    assert Actuation.from_mapping(meta) == actuation
    for policy in (LearnedPolicy.from_onnx(onnx_file), controller_of_module(load_run(run_dir), run_actuation(run_dir))):
        assert policy.actuation == actuation
        np.testing.assert_allclose(policy.kp, actuation.gains()[0])
        np.testing.assert_allclose(policy.kp, json.loads(meta["kp"]))
        np.testing.assert_allclose(policy.actuation.nominal(), json.loads(meta["nominal_pose"]))
    assert meta["train_command"] == (run_dir / "command.txt").read_text().splitlines()[0] and "reward_weights" in meta
    out = tmp_path / "ev"
    result = runner.invoke(app, ["evaluate", "-a", "ours", "-a", "dpc", "--policy", str(onnx_file), "--rollouts", "1",
                                 "--forces", "550", "--directions", "0", "--bodies", "torso", "--workers", "1",
                                 "--out", str(out)])
    assert result.exit_code == 0, result.output
    summary = json.loads((out / "summary.json").read_text())["stance-push"]
    assert summary["ours"]["n_rollouts"] == 1 and np.isfinite(summary["ours"]["contact_force"])


def test_a_checkpoint_exports_to_the_same_file_after_its_run_is_resumed(run_dir, tmp_path):
    # a screen's --resume identifies a candidate by its file's hash: a resume must not change an earlier export
    resumed = tmp_path / "run"
    shutil.copytree(run_dir, resumed)
    with open(resumed / "command.txt", "a") as f:
        f.write(f"g1fall train --resume {resumed}\n")
    for src, name in ((run_dir, "a.onnx"), (resumed, "b.onnx")):
        assert runner.invoke(app, ["export", str(src), "--onnx", str(tmp_path / name)]).exit_code == 0
    assert (tmp_path / "a.onnx").read_bytes() == (tmp_path / "b.onnx").read_bytes()


def test_a_run_folder_is_evaluated_as_its_exported_file(run_dir, tmp_path):
    """``-a NAME=RUN_DIR`` exports the run once into OUT/policies/ and the benchmark runs that file: the same
    numbers as exporting by hand, and a --resume that finds the same sha256 (the export is deterministic)."""
    out, by_hand = tmp_path / "ev", tmp_path / "hand.onnx"
    args = ["evaluate", "-a", f"mine={run_dir}", "--rollouts", "1", "--forces", "550", "--directions", "0",
            "--bodies", "torso", "--workers", "1", "--out", str(out)]
    result = runner.invoke(app, args)
    assert result.exit_code == 0, result.output
    assert (out / "policies" / "mine.onnx").is_file()
    assert runner.invoke(app, ["export", str(run_dir), "--onnx", str(by_hand)]).exit_code == 0
    assert (out / "policies" / "mine.onnx").read_bytes() == by_hand.read_bytes()
    run = json.loads((out / "run.json").read_text())["algorithms"]["mine"]
    assert run["role"] == "learned" and len(run["policy_sha256"]) == 64
    result = runner.invoke(app, [*args, "--resume", "-a", "dpc"])  # the same policy: DPC is added beside it
    assert result.exit_code == 0, result.output
    assert set(json.loads((out / "summary.json").read_text())["stance-push"]) == {"mine", "dpc"}


def test_export_a_chosen_checkpoint(run_dir, tmp_path):
    onnx_file = tmp_path / "at512.onnx"
    result = runner.invoke(app, ["export", str(run_dir), "--steps", "512", "--onnx", str(onnx_file)])
    assert result.exit_code == 0, result.output
    import onnxruntime as ort

    meta = ort.InferenceSession(str(onnx_file), providers=["CPUExecutionProvider"]).get_modelmeta().custom_metadata_map
    assert meta["model_file"] == "model_512_steps.zip" and meta["num_timesteps"] == "512"
    # the curriculum's p of the last rollout logged by 512 steps (progress_fraction 0.5 of 512: p = 256 / 256),
    # and the run's whole length, its final model's, which the checkpoint itself does not know
    rows = [r for f in sorted(run_dir.glob("progress*.csv")) for r in csv.DictReader(open(f, newline=""))]
    logged = max((r for r in rows if int(r["time/total_timesteps"]) <= 512), key=lambda r: int(r["time/total_timesteps"]))
    assert meta["curriculum_p"] == f"{float(logged['curriculum/p']):g}" == "1"
    assert meta["run_timesteps"] == str(model_data(run_dir / "final_model.zip")["num_timesteps"])
    running = tmp_path / "running"  # a run that has not ended has no length yet: the key is left out
    shutil.copytree(run_dir, running)
    (running / "final_model.zip").unlink()
    assert runner.invoke(app, ["export", str(running), "--steps", "256", "--onnx", str(onnx_file)]).exit_code == 0
    meta = ort.InferenceSession(str(onnx_file), providers=["CPUExecutionProvider"]).get_modelmeta().custom_metadata_map
    assert "run_timesteps" not in meta and meta["curriculum_p"] == "0"
    result = runner.invoke(app, ["export", str(run_dir), "--steps", "300", "--onnx", str(onnx_file)])
    assert result.exit_code == 2
    assert "no checkpoint at 300 steps" in result.output and "available: 256, 512" in result.output


def test_export_averages_the_weights_of_chosen_checkpoints(run_dir, tmp_path):
    """--average A,B: every weight of the exported network is the mean of the two checkpoints' (and so are the
    folded-in observation statistics); the metadata names the checkpoints."""
    import onnxruntime as ort

    from g1fall.learn.export import load_average

    one, two, mean = load_run(run_dir, 256), load_run(run_dir, 512), load_average(run_dir, [256, 512])
    for key, value in mean.state_dict().items():
        a, b = one.state_dict()[key], two.state_dict()[key]
        if key.endswith("norm.std"):  # sqrt(var + eps): the variances are averaged
            value, a, b = value ** 2, a ** 2, b ** 2
        assert torch.allclose(value, (a + b) / 2, rtol=1e-5, atol=1e-6), key
    assert any(not torch.equal(one.state_dict()[k], two.state_dict()[k]) for k in one.state_dict())  # they differ
    onnx_file = tmp_path / "mean.onnx"
    result = runner.invoke(app, ["export", str(run_dir), "--average", "256,512", "--onnx", str(onnx_file)])
    assert result.exit_code == 0, result.output
    sess = ort.InferenceSession(str(onnx_file), providers=["CPUExecutionProvider"])
    assert sess.get_modelmeta().custom_metadata_map["averaged_checkpoints"] == "256,512"
    history = np.random.default_rng(0).normal(size=(3, 10, 92)).astype(np.float32)
    with torch.no_grad():
        expected = mean(torch.as_tensor(history)).numpy()
    assert np.allclose(sess.run(None, {"history": history})[0], expected, atol=1e-5)


def test_wrong_checkpoint_and_missing_policy_are_one_line_errors(tmp_path):
    bad = tmp_path / "run"
    bad.mkdir()
    (bad / "final_model.zip").write_bytes(b"not a zip")
    with pytest.raises(PolicyError, match="cannot load"):
        load_run(bad)
    result = runner.invoke(app, ["evaluate", "-a", "ours", "--policy", str(tmp_path / "nope.onnx")])
    assert result.exit_code == 2 and "not found" in result.output
    not_ours = tmp_path / "walker.onnx"  # an ONNX file that is not a g1fall export
    from g1fall.sim.assets import walker_onnx

    not_ours.write_bytes(walker_onnx().read_bytes())
    result = runner.invoke(app, ["evaluate", "-a", "ours", "--policy", str(not_ours), "--forces", "350",
                                 "--directions", "0", "--bodies", "torso", "--rollouts", "1", "--out", str(tmp_path / "e")])
    assert result.exit_code == 2 and "not a g1fall policy export" in result.output


@pytest.mark.parametrize(
    "mutate, message",
    [
        (lambda b: b["ppo"].update(lr=1e-3), "unknown key 'G1Fall-v0.ppo.lr'; accepted: learning_rate"),
        (lambda b: b.update(n_envs="four"), "G1Fall-v0.n_envs: expected int, got 'four'"),
        (lambda b: b["reward_weights"].update(torque=-1.0), "unknown key 'G1Fall-v0.reward_weights.torque'"),
        (lambda b: b["curriculum"].update(friction=0.5), "G1Fall-v0.curriculum.friction: expected a range"),
        (lambda b: b["lcp"].update(subsample=0.0), "bad G1Fall-v0.lcp.subsample 0.0; accepted: a number > 0 and <= 1"),
        (lambda b: b["train"].update(learner_threads=-2), "bad G1Fall-v0.train.learner_threads -2; accepted: a number >= 0"),
        (lambda b: b.update(vec_env="grouped"), "unknown vec_env 'grouped'; accepted: shared, subproc, dummy"),
    ],
)
def test_bad_hyperparameters_are_one_line_errors(tmp_path, mutate, message):
    cfg = yaml.safe_load(config_mod.DEFAULT_FILE.read_text())
    mutate(cfg["G1Fall-v0"])
    path = tmp_path / "bad.yml"
    path.write_text(yaml.safe_dump(cfg))
    result = runner.invoke(app, ["train", "--hyperparams", str(path), "--log-dir", str(tmp_path)])
    assert result.exit_code == 2
    assert message in " ".join(result.output.split())
    assert "Traceback" not in result.output
    missing = runner.invoke(app, ["train", "--hyperparams", str(tmp_path / "none.yml")])
    assert missing.exit_code == 2 and "not found" in missing.output


def test_a_run_stopped_before_training_leaves_no_folder(tmp_path, monkeypatch):
    from g1fall.learn import train as train_mod

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(train_mod, "make_vec_env", interrupted)
    result = runner.invoke(app, ["train", "--hyperparams", str(tiny_yaml(tmp_path)), "--log-dir", str(tmp_path / "logs")])
    assert result.exit_code == 130
    assert "interrupted before training started" in result.output and "RUN_DIR" not in result.output
    assert list((tmp_path / "logs" / "ppo").iterdir()) == []  # no empty run folder


def test_progress_lines_for_logs(tmp_path):
    """Without a terminal (nohup, CI) training prints a progress line a minute instead of an invisible bar."""
    from types import SimpleNamespace

    from g1fall.learn.train import ProgressLines

    (tmp_path / "best_score.txt").write_text("0.9100")
    cb = ProgressLines(20_000_000, SimpleNamespace(p=0.5), tmp_path)
    cb.num_timesteps, cb._steps0 = 10_000_000, 9_000_000
    line = cb.line(cb._t0 + 1000.0)  # 1M steps in 1000 s
    assert line == ("10,000,000 / 20,000,000 steps (50.0%), 1,000 steps/s, p 0.50, best selection score 0.9100, "
                    "2 h 46 min left")
    cb.num_timesteps = 20_000_016  # the last rollout overshoots the total by a few steps: nothing is left, not -1 h
    assert cb.line(cb._t0 + 1000.0).endswith(", 0 h 00 min left")


@pytest.mark.parametrize("signum, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_a_background_run_stops_on_sigint_or_sigterm_with_a_checkpoint(tmp_path, signum, code):
    """`nohup g1fall train ... &` from a script starts with SIGINT ignored (bash does that to background jobs)
    and schedulers stop jobs with SIGTERM: both must save a checkpoint and exit 128 + signal, not be ignored
    or kill the run without one."""
    hp = tiny_yaml(tmp_path, n_timesteps=10_000_000)
    logs = tmp_path / "logs"
    proc = subprocess.Popen(
        [sys.executable, "-c", "from g1fall_cli.main import main; main()", "train", "--hyperparams", str(hp),
         "--log-dir", str(logs), "--seed", "1"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_IGN))
    run = logs / "ppo" / "G1Fall-v0_1"
    deadline = time.monotonic() + 120
    while not list((run / "checkpoints").glob("*.zip")) and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.2)
    assert proc.poll() is None, proc.communicate()
    sent = time.time()
    proc.send_signal(signum)
    _, stderr = proc.communicate(timeout=120)
    assert proc.returncode == code, stderr
    assert "interrupted: a checkpoint was saved; continue with --resume" in stderr
    assert "Traceback" not in stderr
    newest = max(p.stat().st_mtime for p in (run / "checkpoints").glob("model_*_steps.zip"))
    assert newest >= sent - 0.01  # written on the signal, not only the periodic one before it


def test_a_29_action_run_widened_to_the_hold_action_resumes_exports_and_evaluates(run_dir, tmp_path):
    """widen_checkpoint: the same deterministic policy with s = 0 (released at once: the soft mapping, exactly), then a
    resume with the hold recipe trains it, its export returns [batch, 30] and says so in its metadata, and the benchmark
    runs it. A config without more actions is refused in one line."""
    from g1fall.learn.algo import FallPPO
    from g1fall.learn.runs import checkpoints
    from g1fall.learn.train import TrainError, widen_checkpoint

    *_, (zip_path, pkl_path, steps) = checkpoints(run_dir)
    hp = tiny_yaml(tmp_path)
    cfg = yaml.safe_load(hp.read_text())
    cfg["G1Fall-v0"]["env"].update(leg_gain_max=1.0, hold_window=3)  # s may release in 3 ticks, then the rule
    (tmp_path / "hold.yml").write_text(yaml.safe_dump(cfg, sort_keys=False))
    hold = config_mod.load(tmp_path / "hold.yml")
    with pytest.raises(TrainError, match="its action has 29 entries, the config's 29"):
        widen_checkpoint(zip_path, pkl_path, config_mod.load(hp), tmp_path / "same")
    run = tmp_path / "hold_run"
    assert widen_checkpoint(zip_path, pkl_path, hold, run, seed=1, new_log_std=-0.5) == steps
    assert config_mod.load(run / "config.yml") == hold  # what the widened checkpoint keeps
    shutil.copy(run_dir / "config.yml", run / "config.yml")
    (run / "run.json").write_text(json.dumps({"seed": 1}))
    old = FallPPO.load(zip_path, device="cpu")
    new = FallPPO.load(run / "checkpoints" / f"model_{steps}_steps.zip", device="cpu")
    assert new.action_space.shape == (30,) and new.num_timesteps == steps
    assert new.policy.log_std[-1].item() == -0.5
    obs = {k: torch.as_tensor(np.random.default_rng(1).normal(size=(6, *s.shape)).astype(np.float32))
           for k, s in old.observation_space.spaces.items()}
    with torch.no_grad():
        a_old, a_new = old.policy._predict(obs, deterministic=True), new.policy._predict(obs, deterministic=True)
    torch.testing.assert_close(a_new[:, :29], a_old, rtol=0, atol=0)
    assert torch.equal(a_new[:, 29], torch.zeros(6))
    result = runner.invoke(app, ["train", "--resume", str(run), "--hyperparams", str(tmp_path / "hold.yml"),
                                 "--timesteps", str(steps + 256)])
    assert result.exit_code == 0, result.output
    trained = FallPPO.load(run / "final_model.zip", device="cpu")
    assert trained.num_timesteps > steps and trained.action_space.shape == (30,)
    onnx_file = tmp_path / "hold.onnx"
    result = runner.invoke(app, ["export", str(run), "--onnx", str(onnx_file)])
    assert result.exit_code == 0, result.output
    policy = LearnedPolicy.from_onnx(onnx_file)
    assert policy.actuation == hold.env.actuation and policy.actuation.n_actions == 30
    import onnxruntime as ort

    meta = ort.InferenceSession(str(onnx_file), providers=["CPUExecutionProvider"]).get_modelmeta()
    meta = meta.custom_metadata_map
    assert meta["n_actions"] == "30" and meta["g1fall_version"] == "6" and meta["hold_window"] == "3.0"
    assert "hold_gate" not in meta  # a hold action and a gate exclude each other
    from g1fall.bench.detector import GATE_FILE

    gated = runner.invoke(app, ["export", str(run), "--onnx", str(tmp_path / "g.onnx"), "--hold-gate", str(GATE_FILE)])
    assert gated.exit_code == 2 and "has a hold action" in gated.output and not (tmp_path / "g.onnx").exists()
    # the release rule travels with the file (a runtime applies it after the window) and the benchmark reads it there
    assert json.loads(meta["hold_release_rule"]) == as_dict(load_detector_config(RELEASE_FILE))
    assert policy.mapper.release.cfg == load_detector_config(RELEASE_FILE)
    doctored = onnx.load(str(onnx_file))
    kept = [p for p in doctored.metadata_props if p.key != "hold_release_rule"]
    del doctored.metadata_props[:]
    doctored.metadata_props.extend(kept)
    onnx.save(doctored, str(tmp_path / "no_rule.onnx"))
    with pytest.raises(PolicyError, match="has hold_window 3 but no readable hold_release_rule metadata"):
        LearnedPolicy.from_onnx(tmp_path / "no_rule.onnx")
    np.testing.assert_allclose(json.loads(meta["hold_kp"]), hold.env.actuation.hold_gains()[0])  # the runtime's hold
    np.testing.assert_allclose(json.loads(meta["hold_target"]), json.loads(meta["default_pose"]))
    out = tmp_path / "ev"
    result = runner.invoke(app, ["evaluate", "--scenario", "walk-break", "-a", "ours", "--policy", str(onnx_file),
                                 "--rollouts", "1", "--speeds", "0.15", "--broken", "left_knee", "--workers", "1",
                                 "--out", str(out)])
    assert result.exit_code == 0, result.output
    summary = json.loads((out / "summary.json").read_text())["walk-break"]
    assert np.isfinite(summary["ours"]["contact_force"])


def test_a_resumed_run_checkpoints_and_evaluates_at_the_steps_an_uninterrupted_run_would(monkeypatch, tmp_path):
    """Checkpoints and selection evaluations fall on multiples of their intervals, counted in env steps since the
    run began, not since the resume: run 33, resumed at 8,152,144 with SB3's call counter, wrote 8,652,144,
    9,152,144, … and no checkpoint at the 12M its selection rule named."""
    from types import SimpleNamespace

    from g1fall.learn import train as train_mod

    saved, evaluated = [], []
    monkeypatch.setattr(train_mod, "save_checkpoint", lambda model, venv, run_dir, steps: saved.append(steps))
    model = SimpleNamespace(num_timesteps=8_152_144, get_vec_normalize_env=lambda: None)
    ckpt = train_mod.AtomicCheckpointCallback(500_000, tmp_path)
    ev = train_mod.BenchmarkEvalCallback(tmp_path, 250_000, 1, Actuation())
    monkeypatch.setattr(ev, "evaluate", lambda: evaluated.append(model.num_timesteps))
    for cb in (ckpt, ev):
        cb.model = model
        cb.on_training_start({}, {})
    while model.num_timesteps < 9_600_000:
        model.num_timesteps += 16
        for cb in (ckpt, ev):
            cb.on_step()
    assert saved == [8_500_000, 9_000_000, 9_500_000]
    assert evaluated == [8_250_000, 8_500_000, 8_750_000, 9_000_000, 9_250_000, 9_500_000]


def test_command_txt_records_the_command_as_typed(tmp_path):
    """command.txt (and the provenance exported from it) names the entry point, not the venv it ran from; so
    does the start command read from a command.txt written before it did."""
    from g1fall.learn.runs import start_command, typed_command

    assert typed_command(["/home/me/g1fall/.venv/bin/g1fall", "train", "--log-dir", "my logs"]) == \
        "g1fall train --log-dir 'my logs'"
    assert typed_command(["g1fall", "train"]) == "g1fall train"
    assert typed_command(["-c", "train"]) == "-c train"  # not the entry point: kept as it ran
    (tmp_path / "command.txt").write_text("/work/main/.venv/bin/g1fall train --seed 1\n"
                                          "/work/main/.venv/bin/g1fall train --resume x\n")
    assert start_command(tmp_path) == "g1fall train --seed 1"
    (tmp_path / "command.txt").write_text("python -m g1fall_cli train\n")
    assert start_command(tmp_path) == "python -m g1fall_cli train"  # not the entry point: kept as it ran
