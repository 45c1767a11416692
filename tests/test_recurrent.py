"""The LSTM policy (``algo: recurrent_ppo``, hyperparams/recurrent.yml) end to end on a tiny budget: train, resume,
export with its state as explicit ONNX inputs and outputs, the exported actions against RecurrentPPO.predict with the
state carried, the runtime's reset at the takeover, evaluate; and the no-history actor of FallPPO."""

from __future__ import annotations

import copy
import hashlib
import inspect
import json

import numpy as np
import onnx
import onnxruntime as ort
import pytest
import torch
import yaml
from g1fall_cli.main import app
from sb3_contrib import RecurrentPPO
from stable_baselines3.common.vec_env import DummyVecEnv
from typer.testing import CliRunner

from g1fall.bench.controllers import LearnedPolicy
from g1fall.bench.rollout import tick
from g1fall.contract import RECURRENT_INPUTS, RECURRENT_OUTPUTS, RecurrentState
from g1fall.learn import config as config_mod
from g1fall.learn.env import G1FallEnv
from g1fall.learn.export import controller_of_module, load_run
from g1fall.learn.policy import deployment_module
from g1fall.learn.recurrent import (
    FallLstmPolicy,
    FallRecurrentPPO,
    _one_layer_states,
    _per_tick_states,
    lcp_penalty,
    tick_states,
)
from g1fall.learn.runs import load_model, load_statistics, make_model, run_files, run_train_config
from g1fall.sim.assets import HYPERPARAMS_DIR

runner = CliRunner()
HIDDEN = 32


def tiny_recurrent(folder, **overrides):
    """hyperparams/recurrent.yml on a test's budget: 2 in-process envs, 128-step rollouts, a small LSTM."""
    cfg = yaml.safe_load((HYPERPARAMS_DIR / "recurrent.yml").read_text())
    block = cfg["G1Fall-v0"]
    block.update(n_envs=2, n_timesteps=1024, vec_env="dummy")
    block["ppo"].update(n_steps=128, batch_size=128, n_epochs=2)
    block["train"].update(checkpoint_every=512, eval_every=1024, eval_rollouts=1)
    block["env"].update(walker_bank_seconds=1.0)
    block["recurrent"].update(lstm_hidden_size=HIDDEN)
    block.update(overrides)
    path = folder / "tiny_recurrent.yml"
    path.write_text(yaml.safe_dump(cfg, sort_keys=False))
    return path


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("recurrent")
    result = runner.invoke(app, ["train", "--hyperparams", str(tiny_recurrent(tmp)), "--log-dir", str(tmp / "logs"),
                                 "--seed", "4"])
    assert result.exit_code == 0, result.output
    return tmp / "logs" / "ppo" / "G1Fall-v0_1"


@pytest.fixture(scope="module")
def onnx_file(run_dir, tmp_path_factory):
    path = tmp_path_factory.mktemp("lstm_export") / "lstm.onnx"
    result = runner.invoke(app, ["export", str(run_dir), "--onnx", str(path)])
    assert result.exit_code == 0, result.output
    return path


def test_the_recurrent_recipe_trains_a_recurrent_ppo_run_folder(run_dir):
    for name in ("config.yml", "final_model.zip", "vecnormalize.npz", "best_model.zip", "eval.csv"):
        assert (run_dir / name).is_file(), name
    assert {p.name for p in (run_dir / "checkpoints").iterdir()} >= {"model_512_steps.zip",
                                                                     "model_vecnormalize_1024_steps.npz"}
    cfg = run_train_config(run_dir)
    assert cfg.algo == "recurrent_ppo" and cfg.recurrent.lstm_hidden_size == HIDDEN
    model = load_model(run_files(run_dir)[0], cfg)
    assert isinstance(model, FallRecurrentPPO) and isinstance(model.policy, FallLstmPolicy)
    # the actor reads the current observation only; the critic [obs, privileged], as FallPPO's
    assert model.policy.lstm_actor.input_size == 92
    assert model.policy.lstm_critic.input_size == 92 + model.observation_space["privileged"].shape[0]
    header = (run_dir / "progress.csv").read_text().splitlines()[0].split(",")
    assert "curriculum/p" in header and "rewards/body_contact" in header  # FallPPO's callbacks


def test_a_recurrent_run_resumes_from_its_checkpoint(run_dir, tmp_path):
    import shutil

    resumed = tmp_path / "run"
    shutil.copytree(run_dir, resumed)
    result = runner.invoke(app, ["train", "--resume", str(resumed), "--timesteps", "1280"])
    assert result.exit_code == 0, result.output
    assert (resumed / "checkpoints" / "model_1280_steps.zip").is_file()
    hp = yaml.safe_load((resumed / "config.yml").read_text())
    hp["G1Fall-v0"]["algo"] = "fall_ppo"  # what the checkpoint keeps may not change on a resume
    hp["G1Fall-v0"]["policy_kwargs"]["use_roa"] = hp["G1Fall-v0"]["lcp"]["enabled"] = True
    other = tmp_path / "other.yml"
    other.write_text(yaml.safe_dump(hp))
    result = runner.invoke(app, ["train", "--resume", str(resumed), "--hyperparams", str(other),
                                 "--timesteps", "2048"])
    assert result.exit_code == 2 and "with other algo" in result.output, result.output


def test_the_exported_lstm_acts_as_recurrent_ppo_predict_over_an_episode(run_dir, onnx_file):
    """One recorded episode of the env (its raw and normalised observations): RecurrentPPO.predict with its state
    carried, and the ONNX file with its state fed back, give the same actions at every step; so does the runtime
    (LearnedPolicy) that carries the state itself."""
    cfg = run_train_config(run_dir)
    model_file, stats_file = run_files(run_dir)
    model = load_model(model_file, cfg)
    stats = load_statistics(stats_file)
    venv = stats.vecnormalize(DummyVecEnv([lambda: G1FallEnv(cfg.env_config())]))
    venv.training, venv.norm_reward = False, False
    venv.seed(11)
    obs = venv.reset()
    sess = ort.InferenceSession(str(onnx_file), providers=["CPUExecutionProvider"])
    policy = LearnedPolicy.from_onnx(onnx_file)
    assert policy.recurrent
    state, start = None, np.ones(1, dtype=bool)
    h, c = RecurrentState(1, HIDDEN).zeros()
    steps = 0
    while True:
        expected, state = model.predict(obs, state=state, episode_start=start, deterministic=True)
        raw = venv.get_original_obs()["history"].astype(np.float32)
        action, h, c = sess.run(None, {"history": raw, "lstm_h": h, "lstm_c": c})
        np.testing.assert_allclose(action, expected, atol=1e-5)
        np.testing.assert_allclose(h, state[0], atol=1e-5)
        np.testing.assert_allclose(policy._run(raw), expected[0], atol=1e-5)  # the runtime carries it alike
        obs, _, done, _ = venv.step(expected)
        start = done
        steps += 1
        if done[0]:
            break
    assert steps == int(round(cfg.env.episode_seconds * 50))  # a whole episode, the state carried through it
    venv.close()


def test_the_state_is_reset_at_every_takeover(onnx_file, run_dir, world):
    """The runtime (file or in-memory module) zeroes the state when it takes over: after some ticks and a reset it
    acts as a fresh policy does."""
    for make in (lambda: LearnedPolicy.from_onnx(onnx_file),
                 lambda: controller_of_module(load_run(run_dir), run_train_config(run_dir).env.actuation)):
        used, fresh = make(), make()
        world.reset()
        used.reset(world)
        for _ in range(5):
            tick(world, used)
        world.reset()
        used.reset(world)
        fresh.reset(world)
        first = used.act(world)[0]
        np.testing.assert_allclose(first, fresh.act(world)[0], atol=1e-6)


def test_the_export_carries_the_state_in_its_metadata_and_evaluates(run_dir, onnx_file, tmp_path):
    meta = {p.key: p.value for p in onnx.load(str(onnx_file)).metadata_props}
    assert meta["g1fall_version"] == "7"
    assert RecurrentState.from_json(meta["recurrent_state"]) == RecurrentState(1, HIDDEN)
    sess = ort.InferenceSession(str(onnx_file), providers=["CPUExecutionProvider"])
    assert [i.name for i in sess.get_inputs()] == ["history", *RECURRENT_INPUTS]
    assert [o.name for o in sess.get_outputs()] == ["action", *RECURRENT_OUTPUTS]
    # a batch of 3 robots: the state's batch axis is free, as the history's
    history = np.random.default_rng(0).normal(0, 1, (3, 10, 92)).astype(np.float32)
    h, c = RecurrentState(1, HIDDEN).zeros(3)
    action, h1, _ = sess.run(None, {"history": history, "lstm_h": h, "lstm_c": c})
    with torch.no_grad():
        expected = load_run(run_dir)(torch.as_tensor(history), torch.as_tensor(h), torch.as_tensor(c))
    np.testing.assert_allclose(action, expected[0].numpy(), atol=1e-5)
    np.testing.assert_allclose(h1, expected[1].numpy(), atol=1e-5)
    out = tmp_path / "ev"
    result = runner.invoke(app, ["evaluate", "-a", f"lstm={onnx_file}", "-a", "dpc", "--rollouts", "1", "--forces",
                                 "550", "--directions", "0", "--bodies", "torso", "--workers", "1", "--out", str(out)])
    assert result.exit_code == 0, result.output
    summary = json.loads((out / "summary.json").read_text())["stance-push"]
    assert summary["lstm"]["n_rollouts"] == 1 and np.isfinite(summary["lstm"]["contact_force"])


def _one_line_exit_2(args):
    result = runner.invoke(app, args)
    assert result.exit_code == 2, result.output
    assert len(result.output.strip().splitlines()) == 1, result.output
    return result.output


def test_bad_recurrent_input_is_one_line_exit_2(run_dir, onnx_file, tmp_path):
    hp = str(tiny_recurrent(tmp_path))
    logs = tmp_path / "logs"
    assert "lcp.path acting with algo recurrent_ppo; accepted: deployed" in _one_line_exit_2(
        ["train", "--hyperparams", hp, "--log-dir", str(logs), "-p", "lcp.path=acting"])
    assert "use_roa true with algo recurrent_ppo; accepted: false" in _one_line_exit_2(
        ["train", "--hyperparams", hp, "--log-dir", str(logs), "-p", "policy_kwargs.use_roa=true"])
    assert "unknown algo 'lstm'; accepted: fall_ppo, recurrent_ppo" in _one_line_exit_2(
        ["train", "--hyperparams", hp, "--log-dir", str(logs), "-p", "algo=lstm"])
    assert "recurrent.n_lstm_layers 0" in _one_line_exit_2(
        ["train", "--hyperparams", hp, "--log-dir", str(logs), "-p", "recurrent.n_lstm_layers=0"])
    assert not logs.exists()
    assert "is recurrent" in _one_line_exit_2(["export", str(run_dir), "--onnx", str(tmp_path / "two.onnx"),
                                               "--fault-run", str(run_dir)])
    assert not (tmp_path / "two.onnx").exists()
    damaged = onnx.load(str(onnx_file))
    for prop in damaged.metadata_props:
        if prop.key == "recurrent_state":
            prop.value = json.dumps({"layers": 2, "hidden": HIDDEN, "inputs": list(RECURRENT_INPUTS),
                                     "outputs": list(RECURRENT_OUTPUTS)})
    bad = tmp_path / "bad.onnx"
    onnx.save(damaged, str(bad))
    line = _one_line_exit_2(["evaluate", "-a", f"bad={bad}", "--rollouts", "1", "--forces", "550", "--directions",
                             "0", "--bodies", "torso", "--workers", "1", "--out", str(tmp_path / "ev")])
    assert "recurrent g1fall policy takes" in line and not (tmp_path / "ev").exists()


def test_no_history_actor_reads_the_current_observation_only():
    """``use_history: false`` (with ``use_roa: false``): the actor's input is the current observation; the deployed
    network ignores every older row of the history; with ROA it is refused."""
    cfg = config_mod.load()
    with pytest.raises(config_mod.ConfigError, match="use_history false with use_roa true"):
        config_mod.parse({**cfg.to_dict(), "policy_kwargs": {**cfg.to_dict()["policy_kwargs"], "use_history": False}})
    block = cfg.to_dict()
    block["policy_kwargs"].update(use_roa=False, use_history=False)
    model = make_model(config_mod.parse(block), None, seed=0)
    assert model.policy.mlp_extractor.policy_net[0].in_features == 92
    module = deployment_module(model.policy)
    history = np.random.default_rng(1).normal(0, 1, (2, 10, 92)).astype(np.float32)
    other = history.copy()
    other[:, :-1] += 5.0
    with torch.no_grad():
        np.testing.assert_array_equal(module(torch.as_tensor(history)).numpy(), module(torch.as_tensor(other)).numpy())


# ---------------------------------------------------------------------------- LCP on the LSTM
@pytest.fixture(scope="module")
def collected(run_dir):
    """The tiny run's model on 2 envs with one rollout collected (nothing trained on it yet)."""
    cfg = run_train_config(run_dir)
    model_file, stats_file = run_files(run_dir)
    venv = load_statistics(stats_file).vecnormalize(DummyVecEnv([lambda: G1FallEnv(cfg.env_config())] * 2))
    model = load_model(model_file, cfg, venv=venv, seed=3)
    assert model.lcp_enabled  # the recipe's LCP is on
    _, callback = model._setup_learn(model.n_steps * model.n_envs, None)
    callback.on_training_start(locals(), globals())
    assert model.collect_rollouts(model.env, callback, model.rollout_buffer, model.n_steps)
    yield model
    venv.close()


def _update(model, run):
    """Parameters after one update ``run`` from the collected rollout; the model is put back as it was."""
    params = {k: v.clone() for k, v in model.policy.state_dict().items()}
    optimizer = copy.deepcopy(model.policy.optimizer.state_dict())
    n_updates = model._n_updates
    np.random.seed(0)
    torch.manual_seed(0)
    run()
    after = {k: v.clone() for k, v in model.policy.state_dict().items()}
    model.policy.load_state_dict(params)
    model.policy.optimizer.load_state_dict(optimizer)
    model._n_updates = n_updates
    return after


def test_the_lcp_update_follows_sb3_contribs_recurrent_ppo_train(collected):
    """With the penalty's weight at 0 the LCP update is sb3-contrib's RecurrentPPO.train within 1e-7 (the same
    minibatches, the same steps); with weight > 0 it moves the actor's LSTM elsewhere."""
    source = inspect.getsource(RecurrentPPO.train)
    assert hashlib.sha256(source.encode()).hexdigest() == FallRecurrentPPO.SB3_CONTRIB_TRAIN_SHA256, (
        "sb3-contrib's RecurrentPPO.train changed: update FallRecurrentPPO._train_update to follow it and record "
        "its sha256")
    model, coef = collected, collected.lcp_coef
    theirs = _update(model, lambda: RecurrentPPO.train(model))
    try:
        model.lcp_coef = 0.0
        ours = _update(model, model._train_update)
        model.lcp_coef = 10.0
        penalised = _update(model, model._train_update)
    finally:
        model.lcp_coef = coef
    for key in theirs:
        torch.testing.assert_close(ours[key], theirs[key], rtol=0, atol=1e-7, msg=key)
    moved = (penalised["lstm_actor.weight_ih_l0"] - theirs["lstm_actor.weight_ih_l0"]).abs().max()
    assert moved > 1e-6


def _minibatch(model):
    np.random.seed(1)
    return next(iter(model.rollout_buffer.get(model.batch_size)))


def test_tick_states_are_the_state_recurrent_ppo_carries(collected):
    """The state before each tick: after a tick it holds the LSTM output RecurrentPPO computes for that tick, and
    it is zero where an episode starts."""
    policy, batch = collected.policy, _minibatch(collected)
    h, c = tick_states(policy, batch.observations, batch.lstm_states, batch.episode_starts)
    with torch.no_grad():
        out, _ = policy._process_sequence(policy.pi_features_extractor(batch.observations), batch.lstm_states.pi,
                                          batch.episode_starts, policy.lstm_actor)
    n_seq = batch.lstm_states.pi[0].shape[1]
    seq_len = h.shape[1] // n_seq
    starts = batch.episode_starts.reshape(n_seq, seq_len)
    hh, oo = h[-1].reshape(n_seq, seq_len, -1), out.reshape(n_seq, seq_len, -1)
    following = starts[:, 1:] == 0
    assert following.any() and (starts == 1).any()
    torch.testing.assert_close(hh[:, 1:][following], oo[:, :-1][following], rtol=0, atol=1e-6)
    assert hh[starts == 1].abs().max() == 0 and c[-1].reshape(n_seq, seq_len, -1)[starts == 1].abs().max() == 0


def test_the_one_call_paths_equal_the_per_tick_loops(collected):
    """The LSTM pass in one call (training's minibatches, whose episodes start on a sequence's first tick) gives
    sb3-contrib's per-tick loop's outputs, and the states before each tick from one call and the cell recurrence
    equal the per-tick loop's; a start in mid-sequence goes through the loop."""
    from sb3_contrib.common.recurrent.policies import RecurrentActorCriticPolicy

    policy, batch = collected.policy, _minibatch(collected)
    lstm, (h, c) = policy.lstm_actor, batch.lstm_states.pi
    n_seq = h.shape[1]
    with torch.no_grad():
        feats = policy.pi_features_extractor(batch.observations)
        ours, (h1, c1) = policy._process_sequence(feats, (h, c), batch.episode_starts, lstm)
        theirs, (h2, c2) = RecurrentActorCriticPolicy._process_sequence(feats, (h, c), batch.episode_starts, lstm)
        for a, b in ((ours, theirs), (h1, h2), (c1, c2)):
            torch.testing.assert_close(a, b, rtol=0, atol=1e-5)
        seq = feats.reshape(n_seq, -1, lstm.input_size).swapaxes(0, 1)
        starts = batch.episode_starts.reshape(n_seq, -1).swapaxes(0, 1)
        assert not (starts[1:] != 0).any() and (starts[0] == 1).any()
        fast = _one_layer_states(lstm, seq, starts[0], h, c)
        slow = _per_tick_states(lstm, seq, starts, h, c)
        for a, b in zip(fast, slow):
            torch.testing.assert_close(a, b, rtol=0, atol=1e-5)
        mid = batch.episode_starts.clone().reshape(n_seq, -1)
        mid[0, 5] = 1.0  # an episode starting inside a sequence: the loop's reset
        ours, _ = policy._process_sequence(feats, (h, c), mid.flatten(), lstm)
        theirs, _ = RecurrentActorCriticPolicy._process_sequence(feats, (h, c), mid.flatten(), lstm)
        torch.testing.assert_close(ours, theirs, rtol=0, atol=0)


def test_the_lstm_lcp_penalty_constrains_the_deployed_tick(collected):
    """The penalty is ‖∂ log π / ∂o_t‖² of one tick, its gradient reaches the actor's LSTM (and not the critic),
    and it changes when only the LSTM's weights change."""
    policy, batch = collected.policy, _minibatch(collected)
    mask = batch.mask > 1e-8
    args = (policy, batch.observations, batch.actions, batch.lstm_states, batch.episode_starts, mask)
    gp = lcp_penalty(*args)
    assert gp.item() > 0
    grads = torch.autograd.grad(gp, [policy.lstm_actor.weight_ih_l0, policy.lstm_critic.weight_ih_l0],
                                allow_unused=True)
    assert grads[0] is not None and grads[0].abs().max() > 0 and grads[1] is None
    # one tick by hand: the deployed network's step from the state before it
    k = int(torch.nonzero(mask)[3])
    h, c = tick_states(policy, batch.observations, batch.lstm_states, batch.episode_starts)
    o = batch.observations["obs"][k:k + 1].clone().requires_grad_()
    out, _ = policy.lstm_actor(o.unsqueeze(0), (h[:, k:k + 1], c[:, k:k + 1]))
    dist = policy._get_action_dist_from_latent(policy.mlp_extractor.forward_actor(out[0]))
    (g,) = torch.autograd.grad(dist.log_prob(batch.actions[k:k + 1]).sum(), o)
    one = torch.zeros_like(mask)
    one[k] = True
    torch.testing.assert_close(lcp_penalty(*args[:-1], one), g.pow(2).sum(), rtol=1e-5, atol=1e-7)
    saved = policy.lstm_actor.weight_hh_l0.detach().clone()
    with torch.no_grad():
        policy.lstm_actor.weight_hh_l0.mul_(1.5)
    try:
        assert abs(lcp_penalty(*args).item() - gp.item()) > 1e-6 * gp.item()
    finally:
        with torch.no_grad():
            policy.lstm_actor.weight_hh_l0.copy_(saved)
