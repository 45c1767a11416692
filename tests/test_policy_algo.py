"""ROAPolicy, FallPPO and the deployment export, on a tiny synthetic env with the G1 env's Dict interface."""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from gymnasium import spaces
from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

from g1fall.learn.algo import FallPPO, evaluate_with_lcp, roa_lambda, roa_losses
from g1fall.learn.export import export_onnx
from g1fall.learn.policy import DeploymentPolicy, ROAPolicy, deployment_module

th.set_num_threads(1)

N_OBS, N_PRIV, N_ACT, HIST = 7, 5, 3, 10
SMALL = {"net_arch": {"pi": [32, 32], "vf": [32, 32]}, "encoder_arch": [16], "latent_dim": 4}
ROA_KEYS = ("train/roa_loss", "train/roa_lambda", "train/adaptation_loss", "train/lcp_penalty", "train/use_estimate")


class ToyFallEnv(gym.Env):
    """Random linear dynamics with the fall env's observation dict; 20-step episodes."""

    def __init__(self, seed: int = 0) -> None:
        self.observation_space = spaces.Dict(
            obs=spaces.Box(-np.inf, np.inf, (N_OBS,), np.float32),
            history=spaces.Box(-np.inf, np.inf, (HIST, N_OBS), np.float32),
            privileged=spaces.Box(-np.inf, np.inf, (N_PRIV,), np.float32),
        )
        self.action_space = spaces.Box(-1.0, 1.0, (N_ACT,), np.float32)
        rng = np.random.default_rng(seed)
        self._a = rng.normal(0, 0.3, (N_OBS, N_OBS))
        self._b = rng.normal(0, 0.5, (N_OBS, N_ACT))
        self._c = rng.normal(0, 0.5, (N_OBS, N_PRIV))

    def _dict(self) -> dict[str, np.ndarray]:
        return {"obs": self._x.copy(), "history": self._hist.copy(), "privileged": self._p.copy()}

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        self._t = 0
        self._p = self.np_random.normal(size=N_PRIV).astype(np.float32)
        self._x = self.np_random.normal(size=N_OBS).astype(np.float32)
        self._hist = np.repeat(self._x[None], HIST, axis=0)
        return self._dict(), {}

    def step(self, action: np.ndarray):
        self._t += 1
        noise = self.np_random.normal(0, 0.1, N_OBS)
        x = np.tanh(self._a @ self._x + self._b @ action + 0.1 * self._c @ self._p + noise)
        self._x = x.astype(np.float32)
        self._hist = np.concatenate([self._hist[1:], self._x[None]])
        reward = float(-np.sum(self._x**2))
        return self._dict(), reward, False, self._t >= 20, {}


def make_venv(n: int = 2) -> VecNormalize:
    return VecNormalize(DummyVecEnv([lambda i=i: ToyFallEnv(i) for i in range(n)]), norm_reward=True)


def make_model(env: VecNormalize | None = None, policy_kwargs: dict | None = None, **kwargs) -> FallPPO:
    kwargs = {"n_steps": 64, "batch_size": 64, "n_epochs": 2, "seed": 0, "device": "cpu"} | kwargs
    return FallPPO("ROAPolicy", env or make_venv(), policy_kwargs=SMALL | (policy_kwargs or {}), **kwargs)


def batch(space: spaces.Dict, n: int = 16, seed: int = 0) -> dict[str, th.Tensor]:
    rng = np.random.default_rng(seed)
    return {k: th.as_tensor(rng.normal(size=(n, *s.shape)), dtype=th.float32) for k, s in space.spaces.items()}


def grads_of(module: th.nn.Module) -> bool:
    """Whether any parameter of the module got a non-zero gradient."""
    return any(p.grad is not None and bool(p.grad.abs().sum() > 0) for p in module.parameters())


def module_groups(policy: ROAPolicy) -> dict[str, list[th.nn.Module]]:
    return {
        "encoder": [policy.encoder],
        "adaptation": [policy.adaptation],
        "actor": [policy.mlp_extractor.policy_net, policy.action_net],
        "critic": [policy.mlp_extractor.value_net, policy.value_net],
    }


def touched(policy: ROAPolicy) -> set[str]:
    return {name for name, mods in module_groups(policy).items() if any(grads_of(m) for m in mods)}


@pytest.fixture(scope="module")
def trained() -> FallPPO:
    """A FallPPO trained for 512 steps, with an estimate rollout every 2nd iteration."""
    model = make_model(estimate_every=2)
    model.learn(512)
    return model


def test_policy_shapes_and_main_optimizer_excludes_adaptation() -> None:
    policy = make_model().policy
    obs = batch(policy.observation_space)
    z, z_hat = policy.latents(obs)
    assert z.shape == z_hat.shape == (16, 4)
    actions, values, log_prob = policy(obs)
    assert actions.shape == (16, N_ACT) and values.shape == (16, 1) and log_prob.shape == (16,)
    main = {id(p) for g in policy.optimizer.param_groups for p in g["params"]}
    assert main and not main & {id(p) for p in policy.adaptation.parameters()}
    assert {id(p) for p in policy.encoder.parameters()} <= main


def test_loss_gradients_reach_only_their_modules() -> None:
    model = make_model()
    policy = model.policy
    obs = batch(policy.observation_space)
    actions = th.rand(16, N_ACT) * 2 - 1

    z, z_hat = policy.latents(obs)
    regulariser, adaptation = roa_losses(z, z_hat)
    assert th.isfinite(regulariser) and th.isfinite(adaptation) and regulariser > 0
    policy.zero_grad(set_to_none=True)
    regulariser.backward()
    assert touched(policy) == {"encoder"}

    policy.zero_grad(set_to_none=True)
    adaptation.backward()
    assert touched(policy) == {"adaptation"}

    policy.zero_grad(set_to_none=True)
    _, _, _, gp = evaluate_with_lcp(policy, obs, actions, path="acting")
    assert th.isfinite(gp) and gp > 0
    gp.backward()
    assert "actor" in touched(policy) and not {"critic", "adaptation"} & touched(policy)

    # on the deployed path the penalty constrains φ too: the history → φ → actor path is what deploys
    policy.zero_grad(set_to_none=True)
    _, _, _, gp = evaluate_with_lcp(policy, obs, actions, path="deployed")
    gp.backward()
    assert {"actor", "adaptation"} <= touched(policy) and "critic" not in touched(policy)


def test_deployed_lcp_penalty_depends_on_phi_alone_changed() -> None:
    """Changing only φ's weights changes the deployed-path penalty (on a rollout acted with z), not the acting one."""
    policy = make_model().policy
    obs = batch(policy.observation_space)
    actions = th.rand(16, N_ACT) * 2 - 1
    before = {path: evaluate_with_lcp(policy, obs, actions, path=path)[3].item() for path in ("deployed", "acting")}
    with th.no_grad():
        for param in policy.adaptation.parameters():
            param.mul_(1.5)
    after = {path: evaluate_with_lcp(policy, obs, actions, path=path)[3].item() for path in ("deployed", "acting")}
    assert after["acting"] == pytest.approx(before["acting"], rel=1e-6)
    assert abs(after["deployed"] - before["deployed"]) > 1e-3 * before["deployed"]


@pytest.mark.parametrize("path", ["deployed", "acting"])
def test_phi_step_carries_the_deployed_lcp_gradient(path: str) -> None:
    """One update from the same start and the same rollout: φ moves differently only when the penalty is taken on
    the deployed path (its gradient reaches φ's own step); the PPO loss never trains φ."""
    phis = {}
    for coef in (0.0, 10.0):
        model = make_model(lcp_coef=coef, lcp_path=path, n_epochs=1, batch_size=128)  # one minibatch
        model.learn(64)  # one rollout, one update: φ's step = the adaptation loss (+ the penalty's share)
        phis[coef] = th.cat([p.detach().flatten() for p in model.policy.adaptation.parameters()])
    moved = not th.allclose(phis[0.0], phis[10.0])
    assert moved == (path == "deployed")


def test_estimate_rollouts_are_evaluated_with_the_estimate() -> None:
    """PPO's ratio at the first minibatch of a rollout acted with ẑ is 1 (it was exp(log π_z − log π_ẑ))."""
    policy = make_model().policy
    obs = batch(policy.observation_space, n=32)
    for use_estimate in (False, True):
        policy.use_estimate = use_estimate
        with th.no_grad():
            actions, _, old_log_prob = policy(obs)
            _, log_prob, _ = policy.evaluate_actions(obs, actions)
        assert th.allclose(th.exp(log_prob - old_log_prob), th.ones(32), atol=1e-5), use_estimate
    policy.use_estimate = False


def test_lcp_subsample_is_the_penalty_of_the_first_samples() -> None:
    policy = make_model().policy
    obs = batch(policy.observation_space, n=16)
    actions = th.rand(16, N_ACT) * 2 - 1
    values, log_prob, _, gp_full = evaluate_with_lcp(policy, obs, actions)
    v_sub, lp_sub, _, gp_sub = evaluate_with_lcp(policy, obs, actions, subsample=0.25)
    first = {k: v[:4] for k, v in obs.items()}
    _, _, _, gp_first4 = evaluate_with_lcp(policy, first, actions[:4])
    # the PPO terms still see the whole minibatch; the penalty is the one of its first 4 samples
    assert th.allclose(v_sub, values) and th.allclose(lp_sub, log_prob)
    assert th.allclose(gp_sub, gp_first4) and not th.allclose(gp_sub, gp_full)
    policy.zero_grad(set_to_none=True)
    gp_sub.backward()  # it is minimised like the full penalty: through the deployed path (actor and φ)
    assert {"actor", "adaptation"} <= touched(policy) and "critic" not in touched(policy)


def test_train_threads_apply_during_the_update_only() -> None:
    model = make_model(train_threads=2)
    before = th.get_num_threads()
    th.set_num_threads(1)  # what g1fall train sets for collection
    seen = []
    update = model._train_update
    model._train_update = lambda: (seen.append(th.get_num_threads()), update())
    try:
        model.learn(128)
        assert seen and set(seen) == {2} and th.get_num_threads() == 1
    finally:
        th.set_num_threads(before)


def test_lcp_without_roa_uses_history() -> None:
    policy = make_model(policy_kwargs={"use_roa": False}).policy
    obs = batch(policy.observation_space)
    _, _, _, gp = evaluate_with_lcp(policy, obs, th.zeros(16, N_ACT))
    assert th.isfinite(gp) and gp > 0
    assert policy.adaptation_parameters() == [] and policy.encoder is None


def test_lambda_schedule() -> None:
    args = {"start": 0.0, "end": 0.1, "delay": 0.1, "ramp": 0.4}
    assert roa_lambda(0.0, **args) == 0.0
    assert roa_lambda(0.05, **args) == 0.0
    assert roa_lambda(0.3, **args) == pytest.approx(0.05)
    assert roa_lambda(0.5, **args) == pytest.approx(0.1)
    assert roa_lambda(1.0, **args) == pytest.approx(0.1)
    assert roa_lambda(0.2, start=0.0, end=1.0, delay=0.1, ramp=0.0) == 1.0


def test_use_estimate_switches_latent() -> None:
    policy = make_model().policy
    obs = batch(policy.observation_space, n=4)
    with th.no_grad():
        z, z_hat = policy.latents(obs)
        assert not th.allclose(z, z_hat)
        policy.use_estimate = False
        a_z = policy._predict(obs, deterministic=True)
        policy.use_estimate = True
        a_hat = policy._predict(obs, deterministic=True)
        expected = policy.action_net(policy.mlp_extractor.policy_net(th.cat([obs["obs"], z_hat], 1)))
        # evaluate_actions follows use_estimate too (the rollout's own latent)
        _, lp_est, _ = policy.evaluate_actions(obs, a_z)
        policy.use_estimate = False
        _, lp_z, _ = policy.evaluate_actions(obs, a_z)
    assert not th.allclose(a_z, a_hat)
    assert th.allclose(a_hat, expected)
    assert not th.allclose(lp_est, lp_z)


def test_learn_logs_and_save_load_continue(trained: FallPPO, tmp_path: Path) -> None:
    logged = trained.logger.name_to_value
    for key in ROA_KEYS + ("train/value_loss", "train/approx_kl", "train/policy_gradient_loss"):
        assert key in logged and np.isfinite(logged[key]), key
    assert logged["train/lcp_penalty"] > 0 and logged["train/adaptation_loss"] > 0
    assert trained._train_iterations == 4 and trained.policy.use_estimate  # 4 % 2 == 0: next rollout uses ẑ
    adapt_state = trained.adaptation_optimizer.state_dict()["state"]
    assert adapt_state  # φ's optimizer did steps

    path = tmp_path / "model.zip"
    trained.save(path)
    env = trained.get_env()
    loaded = FallPPO.load(path, env=env, device="cpu")
    assert isinstance(loaded.policy, ROAPolicy) and loaded.roa_lambda_end == trained.roa_lambda_end
    for key, value in adapt_state[0].items():
        assert th.equal(th.as_tensor(loaded.adaptation_optimizer.state_dict()["state"][0][key]), th.as_tensor(value))
    for a, b in zip(trained.policy.state_dict().values(), loaded.policy.state_dict().values(), strict=True):
        assert th.equal(a, b)
    loaded.learn(128, reset_num_timesteps=False)
    assert loaded.num_timesteps > trained.num_timesteps


def test_deployment_ignores_privileged_and_matches_policy(trained: FallPPO, tmp_path: Path) -> None:
    pytest.importorskip("onnxruntime")
    import onnx
    import onnxruntime as ort

    venv: VecNormalize = trained.get_env()
    policy = trained.policy
    module = deployment_module(policy, venv.obs_rms, clip_obs=venv.clip_obs, epsilon=venv.epsilon)
    assert isinstance(module, DeploymentPolicy)

    rng = np.random.default_rng(1)
    hist = rng.normal(0, 2, (5, HIST, N_OBS)).astype(np.float32)
    with th.no_grad():
        out = module(th.as_tensor(hist))
        policy.use_estimate = True
        for seed in (0, 1):  # two different privileged inputs: the policy acting on ẑ must not care
            raw = {"obs": hist[:, -1], "history": hist, "privileged": rng.normal(0, 5, (5, N_PRIV)).astype(np.float32)}
            norm = venv.normalize_obs(raw)
            ref = policy._predict({k: th.as_tensor(v) for k, v in norm.items()}, deterministic=True).clamp(-1, 1)
            assert th.allclose(out, ref, atol=1e-5), seed
    assert out.shape == (5, N_ACT) and out.abs().max() <= 1.0

    path = export_onnx(module, tmp_path / "policy.onnx", N_OBS, HIST, metadata={"n_obs": str(N_OBS), "algo": "roa"})
    props = {p.key: p.value for p in onnx.load(str(path)).metadata_props}
    assert props == {"n_obs": str(N_OBS), "algo": "roa"}
    session = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    assert [i.name for i in session.get_inputs()] == ["history"]
    (onnx_out,) = session.run(["action"], {"history": hist})
    np.testing.assert_allclose(onnx_out, out.numpy(), atol=1e-5)


@pytest.mark.parametrize(
    "policy_kwargs, kwargs",
    [({"use_roa": False}, {}), ({}, {"lcp_enabled": False}), ({}, {"roa_enabled": False})],
    ids=["no_roa_policy", "no_lcp", "no_roa_algo"],
)
def test_ablations_train(policy_kwargs: dict, kwargs: dict, tmp_path: Path) -> None:
    model = make_model(policy_kwargs=policy_kwargs, **kwargs)
    model.learn(256)
    logged = model.logger.name_to_value
    if not model.roa_active:
        assert logged["train/roa_loss"] == 0.0 and logged["train/adaptation_loss"] == 0.0
        assert not model.policy.use_estimate
    if not model.lcp_enabled:
        assert logged["train/lcp_penalty"] == 0.0
    assert np.isfinite(logged["train/value_loss"])
    if not model.policy.use_roa:  # deployment from the flattened history, and save/load without φ's optimizer
        module = deployment_module(model.policy, model.get_env().obs_rms)
        assert module(th.zeros(2, HIST, N_OBS)).shape == (2, N_ACT)
        model.save(tmp_path / "m.zip")
        assert FallPPO.load(tmp_path / "m.zip", device="cpu").adaptation_optimizer is None


def test_rejects_other_policies() -> None:
    with pytest.raises(TypeError, match="ROAPolicy"):
        FallPPO("MultiInputPolicy", make_venv(), n_steps=64, batch_size=64, device="cpu")


def test_fall_ppo_follows_the_installed_sb3_ppo_train():
    """``FallPPO._train_update`` is SB3 2.9.2's ``PPO.train`` with the ROA and LCP terms added (pyproject pins
    stable-baselines3 to 2.9.x). If the installed SB3's loop differs, this fails, so that the copy is brought in
    line with it rather than silently optimising what an older SB3 did."""
    import hashlib
    import inspect

    from stable_baselines3 import PPO

    from g1fall.learn.algo import FallPPO

    source = inspect.getsource(PPO.train)
    assert hashlib.sha256(source.encode()).hexdigest() == FallPPO.SB3_PPO_TRAIN_SHA256, (
        "stable-baselines3's PPO.train changed: update FallPPO._train_update to follow it and record its sha256")
