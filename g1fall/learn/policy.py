"""Regularized Online Adaptation (ROA) actor-critic for SB3, and its deployment-time network.

ROA (Fu, Cheng, Pathak, CoRL 2022) trains in one phase what RMA trains in two: a privileged encoder μ maps
simulator-only information ``e`` to a latent ``z``, an adaptation module φ estimates it from the observation
history (``ẑ``), and a regulariser pulls ``z`` towards ``ẑ`` so the policy learns to rely on what is
estimable. The actor consumes ``[obs, z]`` (or ``[obs, ẑ]`` when :attr:`ROAPolicy.use_estimate` is set);
the critic is asymmetric and sees ``[obs, privileged]``. At deployment only φ is used (:class:`DeploymentPolicy`).

The observation space is a ``spaces.Dict`` with keys ``obs`` (n_obs,), ``history`` (H, n_obs) and
``privileged`` (n_priv,). The losses that train μ and φ live in :mod:`g1fall.learn.algo`.
"""

from __future__ import annotations

import copy
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.distributions import Distribution
from stable_baselines3.common.policies import ActorCriticPolicy
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from stable_baselines3.common.type_aliases import PyTorchObs, Schedule
from torch import nn

OBS_KEYS = ("obs", "history", "privileged")


class DictPassthrough(BaseFeaturesExtractor):
    """Features extractor that returns the observation dict unchanged.

    SB3 requires a features extractor; ROAPolicy routes the dict keys to its own modules instead.
    """

    def __init__(self, observation_space: spaces.Dict) -> None:
        super().__init__(observation_space, features_dim=1)  # features_dim is unused but must be > 0

    def forward(self, observations: dict[str, th.Tensor]) -> dict[str, th.Tensor]:  # type: ignore[override]
        return observations


def mlp(
    in_dim: int, hidden: Sequence[int], activation_fn: type[nn.Module], out_dim: int | None = None
) -> nn.Sequential:
    """Linear+activation per hidden size, plus an optional bare output Linear."""
    layers: list[nn.Module] = []
    for size in hidden:
        layers += [nn.Linear(in_dim, size), activation_fn()]
        in_dim = size
    if out_dim is not None:
        layers.append(nn.Linear(in_dim, out_dim))
    return nn.Sequential(*layers)


class AdaptationModule(nn.Module):
    """φ: observation history (B, H, n_obs) → latent estimate ẑ (B, latent_dim), by temporal convolution.

    Per-step Linear(n_obs→30)+ELU, Conv1d(30→20, k=4, s=2)+ELU, Conv1d(20→10, k=2, s=1)+ELU, flatten, Linear.
    """

    def __init__(self, n_obs: int, history_len: int, latent_dim: int) -> None:
        super().__init__()
        steps = (history_len - 4) // 2 + 1 - 1  # length after conv(k=4, s=2) then conv(k=2, s=1)
        if steps < 1:
            raise ValueError(f"history of {history_len} steps is too short for the adaptation module (needs >= 6)")
        self.embed = nn.Sequential(nn.Linear(n_obs, 30), nn.ELU())
        self.conv = nn.Sequential(
            nn.Conv1d(30, 20, kernel_size=4, stride=2), nn.ELU(), nn.Conv1d(20, 10, kernel_size=2, stride=1), nn.ELU()
        )
        self.head = nn.Linear(10 * steps, latent_dim)

    def forward(self, history: th.Tensor) -> th.Tensor:
        x = self.embed(history).transpose(1, 2)  # (B, 30, H): Conv1d convolves over the last axis, i.e. time
        return self.head(self.conv(x).flatten(1))


class ROAExtractor(nn.Module):
    """Actor and critic MLP trunks with different input sizes (SB3's MlpExtractor assumes one shared input).

    Keeps SB3's ``mlp_extractor`` interface (``forward_actor``, ``forward_critic``, ``latent_dim_pi/vf``).
    """

    def __init__(self, pi_in: int, vf_in: int, pi: Sequence[int], vf: Sequence[int], activation_fn: type[nn.Module]):
        super().__init__()
        self.policy_net = mlp(pi_in, pi, activation_fn)
        self.value_net = mlp(vf_in, vf, activation_fn)
        self.latent_dim_pi = pi[-1] if pi else pi_in
        self.latent_dim_vf = vf[-1] if vf else vf_in

    def forward_actor(self, x: th.Tensor) -> th.Tensor:
        return self.policy_net(x)

    def forward_critic(self, x: th.Tensor) -> th.Tensor:
        return self.value_net(x)

    def forward(self, pi_x: th.Tensor, vf_x: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
        return self.forward_actor(pi_x), self.forward_critic(vf_x)


ACTIVATION_FNS: dict[str, type[nn.Module]] = {"elu": nn.ELU, "relu": nn.ReLU, "tanh": nn.Tanh}  # by YAML name


@dataclass
class PolicyParams:
    """``policy_kwargs:`` of a run (the YAML block); :class:`ROAPolicy`'s own defaults are these."""

    net_arch: dict[str, list[int]] = field(default_factory=lambda: {"pi": [256, 256], "vf": [256, 256]},
                                           metadata={"schema": {"pi": list, "vf": list}})
    activation_fn: str = "elu"  # a key of ACTIVATION_FNS
    log_std_init: float = -1.0
    use_roa: bool = True  # false: actor on [obs, flattened history], no encoder (ablation)
    use_history: bool = True  # false (with use_roa false): actor on the current observation only (ablation)
    latent_dim: int = 20
    encoder_arch: list[int] = field(default_factory=lambda: [64])


def _hold_masked_sum(per_entry: th.Tensor, hold_live: th.Tensor) -> th.Tensor:
    """Per-entry log-probabilities (or entropies) summed over the action, s = the last entry only where live."""
    return per_entry[:, :-1].sum(dim=1) + per_entry[:, -1] * hold_live[:, 0]


class ROAPolicy(ActorCriticPolicy):
    """Actor-critic with a privileged encoder μ, an adaptation module φ and an asymmetric critic.

    :param net_arch: ``dict(pi=[...], vf=[...])`` or one list used for both (default 256-256 each).
    :param activation_fn: activation of the actor, critic and encoder MLPs (default ELU).
    :param encoder_arch: hidden sizes of μ (its output size is ``latent_dim``).
    :param latent_dim: size of z and ẑ.
    :param use_roa: False is the ablation without μ/φ: the actor sees ``[obs, flattened history]``.
    :param use_history: False (with ``use_roa`` False) is the ablation without any memory: the actor sees ``obs``
        only, the current observation.
    """

    def __init__(
        self,
        observation_space: spaces.Dict,
        action_space: spaces.Space,
        lr_schedule: Schedule,
        net_arch: list[int] | dict[str, list[int]] | None = None,
        activation_fn: type[nn.Module] = nn.ELU,
        *args: Any,
        encoder_arch: Sequence[int] | None = None,
        latent_dim: int = PolicyParams.latent_dim,
        use_roa: bool = PolicyParams.use_roa,
        use_history: bool = PolicyParams.use_history,
        **kwargs: Any,
    ) -> None:
        if not isinstance(observation_space, spaces.Dict) or any(k not in observation_space.spaces for k in OBS_KEYS):
            raise ValueError(f"ROAPolicy needs a spaces.Dict observation space with keys {OBS_KEYS}")
        if kwargs.get("features_extractor_class", DictPassthrough) is not DictPassthrough:
            raise ValueError("ROAPolicy builds its own networks; features_extractor_class cannot be changed")
        kwargs["features_extractor_class"] = DictPassthrough
        self.encoder_arch = list(PolicyParams().encoder_arch if encoder_arch is None else encoder_arch)
        self.latent_dim = int(latent_dim)
        self.use_roa = bool(use_roa)
        self.use_history = bool(use_history)
        if self.use_roa and not self.use_history:
            raise ValueError("use_history=False needs use_roa=False: the ROA actor reads the history through φ")
        self.use_estimate = False  # set by FallPPO between rollouts; not part of the saved state
        hist_shape = observation_space["history"].shape
        self.n_obs = int(observation_space["obs"].shape[0])
        self.history_len = int(hist_shape[0])
        self.n_priv = int(observation_space["privileged"].shape[0])
        if hist_shape != (self.history_len, self.n_obs):
            raise ValueError(f"history shape {hist_shape} must be (H, n_obs={self.n_obs})")
        if net_arch is None:
            net_arch = PolicyParams().net_arch
        super().__init__(observation_space, action_space, lr_schedule, net_arch, activation_fn, *args, **kwargs)

    def _get_constructor_parameters(self) -> dict[str, Any]:
        data = super()._get_constructor_parameters()
        data.update(encoder_arch=self.encoder_arch, latent_dim=self.latent_dim, use_roa=self.use_roa,
                    use_history=self.use_history)
        return data

    def _build_mlp_extractor(self) -> None:
        arch = self.net_arch if isinstance(self.net_arch, dict) else {"pi": self.net_arch, "vf": self.net_arch}
        extra = self.latent_dim if self.use_roa else self.history_len * self.n_obs if self.use_history else 0
        self.mlp_extractor = ROAExtractor(
            self.n_obs + extra, self.n_obs + self.n_priv, arch.get("pi", []), arch.get("vf", []), self.activation_fn
        )

    def _build(self, lr_schedule: Schedule) -> None:
        # μ and φ exist before super()._build() so that the main optimizer can be built without φ.
        if self.use_roa:
            self.encoder = mlp(self.n_priv, self.encoder_arch, self.activation_fn, self.latent_dim)
            self.adaptation = AdaptationModule(self.n_obs, self.history_len, self.latent_dim)
        else:
            self.encoder = None
            self.adaptation = None
        super()._build(lr_schedule)
        if self.ortho_init and self.encoder is not None:
            self.encoder.apply(lambda m: self.init_weights(m, gain=np.sqrt(2)))
        # φ is trained by its own optimizer in FallPPO on a supervised loss, never by the PPO loss.
        self.optimizer = self.optimizer_class(self.main_parameters(), lr=lr_schedule(1), **self.optimizer_kwargs)

    def main_parameters(self) -> Iterator[nn.Parameter]:
        """All parameters except the adaptation module's (those the PPO optimizer updates)."""
        skip = {id(p) for p in self.adaptation_parameters()}
        return (p for p in self.parameters() if id(p) not in skip)

    def adaptation_parameters(self) -> list[nn.Parameter]:
        """Parameters of φ (empty without ROA)."""
        return list(self.adaptation.parameters()) if self.adaptation is not None else []

    def latents(self, obs: PyTorchObs) -> tuple[th.Tensor, th.Tensor]:
        """(z, ẑ): privileged-encoder latent and adaptation-module estimate, both with gradients."""
        if not self.use_roa:
            raise RuntimeError("latents() needs use_roa=True")
        obs = self.extract_features(obs)
        return self.encoder(obs["privileged"]), self.adaptation(obs["history"])

    def _actor_input(self, obs: dict[str, th.Tensor], use_estimate: bool) -> th.Tensor:
        if not self.use_roa:
            return th.cat([obs["obs"], obs["history"].flatten(1)], dim=1) if self.use_history else obs["obs"]
        latent = self.adaptation(obs["history"]) if use_estimate else self.encoder(obs["privileged"])
        return th.cat([obs["obs"], latent], dim=1)

    def _critic_input(self, obs: dict[str, th.Tensor]) -> th.Tensor:
        return th.cat([obs["obs"], obs["privileged"]], dim=1)

    def forward(self, obs: PyTorchObs, deterministic: bool = False) -> tuple[th.Tensor, th.Tensor, th.Tensor]:
        """Rollout step: action (with z or ẑ per ``use_estimate``), value and log-probability."""
        obs = self.extract_features(obs)
        latent_pi = self.mlp_extractor.forward_actor(self._actor_input(obs, self.use_estimate))
        values = self.value_net(self.mlp_extractor.forward_critic(self._critic_input(obs)))
        distribution = self._get_action_dist_from_latent(latent_pi)
        actions = distribution.get_actions(deterministic=deterministic)
        log_prob = self._log_prob(distribution, actions, obs)
        return actions.reshape((-1, *self.action_space.shape)), values, log_prob

    @staticmethod
    def _log_prob(distribution: Distribution, actions: th.Tensor, obs: dict[str, th.Tensor]) -> th.Tensor:
        """The action's log-probability; with the hold action (an observation ``hold_live``) s = a[29] counts only
        where it can release the hold: elsewhere the env ignores it, so it is no part of the action taken."""
        if "hold_live" not in obs:
            return distribution.log_prob(actions)
        return _hold_masked_sum(distribution.distribution.log_prob(actions), obs["hold_live"])

    @staticmethod
    def _entropy(distribution: Distribution, obs: dict[str, th.Tensor]) -> th.Tensor:
        if "hold_live" not in obs:
            return distribution.entropy()
        return _hold_masked_sum(distribution.distribution.entropy(), obs["hold_live"])

    def evaluate_actions(self, obs: PyTorchObs, actions: th.Tensor) -> tuple[th.Tensor, th.Tensor, th.Tensor | None]:
        """Training-time evaluation with the latent the rollout was acted with: z, or ẑ while
        :attr:`use_estimate` is set (FallPPO keeps it for the whole update of a rollout acted with ẑ), so that
        PPO's ratio compares the policy with itself."""
        obs = self.extract_features(obs)
        latent_pi = self.mlp_extractor.forward_actor(self._actor_input(obs, self.use_estimate))
        distribution = self._get_action_dist_from_latent(latent_pi)
        values = self.value_net(self.mlp_extractor.forward_critic(self._critic_input(obs)))
        return values, self._log_prob(distribution, actions, obs), self._entropy(distribution, obs)

    def deployed_log_prob(self, obs: PyTorchObs, actions: th.Tensor) -> th.Tensor:
        """log π(a | obs, ẑ = φ(history)): the policy as it deploys, whatever latent the rollout acted with (the LCP
        penalty on the deployed path; gradients reach φ)."""
        obs = self.extract_features(obs)
        distribution = self._get_action_dist_from_latent(self.mlp_extractor.forward_actor(self._actor_input(obs, True)))
        return self._log_prob(distribution, actions, obs)

    def get_distribution(self, obs: PyTorchObs) -> Distribution:
        obs = self.extract_features(obs)
        latent_pi = self.mlp_extractor.forward_actor(self._actor_input(obs, self.use_estimate))
        return self._get_action_dist_from_latent(latent_pi)

    def _predict(self, observation: PyTorchObs, deterministic: bool = False) -> th.Tensor:
        return self.get_distribution(observation).get_actions(deterministic=deterministic)

    def predict_values(self, obs: PyTorchObs) -> th.Tensor:
        obs = self.extract_features(obs)
        return self.value_net(self.mlp_extractor.forward_critic(self._critic_input(obs)))


class Normalizer(nn.Module):
    """VecNormalize's observation normalisation as a module: clip((x - mean) / sqrt(var + eps), ±clip)."""

    def __init__(self, mean: np.ndarray, var: np.ndarray, clip: float, epsilon: float) -> None:
        super().__init__()
        self.register_buffer("mean", th.as_tensor(np.asarray(mean), dtype=th.float32))
        self.register_buffer("std", th.sqrt(th.as_tensor(np.asarray(var), dtype=th.float32) + epsilon))
        self.clip = float(clip)

    def forward(self, x: th.Tensor) -> th.Tensor:
        return th.clamp((x - self.mean) / self.std, -self.clip, self.clip)


class DeploymentPolicy(nn.Module):
    """Deployment network: raw history (B, H, n_obs) → deterministic action in [-1, 1] (B, n_act).

    Uses only what the robot has: the current obs is ``history[:, -1]`` and the latent is φ's estimate ẑ.
    """

    def __init__(
        self,
        policy: ROAPolicy,
        obs_norm: nn.Module | None = None,
        history_norm: nn.Module | None = None,
    ) -> None:
        super().__init__()
        # Copies, so that the exported network is frozen and independent of further training.
        self.use_roa = policy.use_roa
        self.use_history = policy.use_history
        self.adaptation = copy.deepcopy(policy.adaptation) if policy.use_roa else None
        self.actor = copy.deepcopy(policy.mlp_extractor.policy_net)
        self.action_net = copy.deepcopy(policy.action_net)
        self.obs_norm = obs_norm if obs_norm is not None else nn.Identity()
        self.history_norm = history_norm if history_norm is not None else nn.Identity()

    def forward(self, history: th.Tensor) -> th.Tensor:
        obs = self.obs_norm(history[:, -1])
        hist = self.history_norm(history)
        if self.adaptation is not None:
            obs = th.cat([obs, self.adaptation(hist)], dim=1)
        elif self.use_history:
            obs = th.cat([obs, hist.flatten(1)], dim=1)
        return th.clamp(self.action_net(self.actor(obs)), -1.0, 1.0)


def deployment_module(
    policy: ROAPolicy, obs_rms: dict[str, Any] | None = None, clip_obs: float = 10.0, epsilon: float = 1e-8
) -> DeploymentPolicy:
    """Build the deployment network, folding VecNormalize's ``obs_rms`` (``{"obs": rms, "history": rms}``) in."""
    obs_norm = history_norm = None
    if obs_rms is not None:
        obs_norm = Normalizer(obs_rms["obs"].mean, obs_rms["obs"].var, clip_obs, epsilon)
        history_norm = Normalizer(obs_rms["history"].mean, obs_rms["history"].var, clip_obs, epsilon)
    module = DeploymentPolicy(policy, obs_norm, history_norm).to("cpu")
    return module.eval()
