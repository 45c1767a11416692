"""The other memory: sb3-contrib's RecurrentPPO with an LSTM actor that reads the current observation only.

Where :class:`~g1fall.learn.policy.ROAPolicy` remembers through the last 10 observations (φ's estimate ẑ, or the
flattened history), this policy remembers through an LSTM's state (h, c), carried from tick to tick and reset at
the start of every episode, i.e. at the takeover. It is sb3-contrib's ``MlpLstmPolicy``
(:class:`~sb3_contrib.common.recurrent.policies.RecurrentActorCriticPolicy`) on the same env, with one change that
keeps the comparison with FallPPO about the memory alone: the critic stays asymmetric, as FallPPO's is. The actor's
LSTM reads ``obs``; the critic's (``enable_critic_lstm``; else a linear layer) reads ``[obs, privileged]``. The
``history`` key of the observation is never read (its statistics are still kept: one statistics format for every
run folder).

The rewards, curriculum, checkpoints and statistics are FallPPO's (:func:`g1fall.learn.train.train`); the ROA losses
and the LCP penalty are FallPPO's own and do not apply here. The deployment network
(:class:`RecurrentDeployment`) takes the robot's observation history, reads its last row, and carries the
state as explicit inputs and outputs (:class:`g1fall.contract.RecurrentState`).
"""

from __future__ import annotations

import copy
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch as th
from gymnasium import spaces
from sb3_contrib import RecurrentPPO
from sb3_contrib.common.recurrent.policies import RecurrentActorCriticPolicy
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from torch import nn

from g1fall.contract import RecurrentState
from g1fall.learn.algo import with_threads
from g1fall.learn.policy import Normalizer

ACTOR_KEYS = ("obs",)  # the current observation only: the LSTM is the memory
CRITIC_KEYS = ("obs", "privileged")  # FallPPO's asymmetric critic


@dataclass(frozen=True)
class RecurrentParams:
    """``recurrent:``: the LSTM of ``algo: recurrent_ppo`` (sb3-contrib's policy arguments of the same names)."""

    lstm_hidden_size: int = 256
    n_lstm_layers: int = 1
    enable_critic_lstm: bool = True  # false: the critic is a linear layer and its MLP (no memory)


class ObsKeys(BaseFeaturesExtractor):
    """The observation dict's ``keys``, flattened and concatenated in that order."""

    def __init__(self, observation_space: spaces.Dict, keys: Sequence[str] = ACTOR_KEYS) -> None:
        missing = [k for k in keys if k not in observation_space.spaces]
        if missing:
            raise ValueError(f"observation space has no key(s) {missing}; it has {list(observation_space.spaces)}")
        dim = sum(int(np.prod(observation_space[k].shape)) for k in keys)
        super().__init__(observation_space, features_dim=dim)
        self.keys = tuple(keys)

    def forward(self, observations: dict[str, th.Tensor]) -> th.Tensor:  # type: ignore[override]
        return th.cat([observations[k].flatten(1) for k in self.keys], dim=1)


class FallLstmPolicy(RecurrentActorCriticPolicy):
    """sb3-contrib's MlpLstmPolicy with the actor's LSTM on ``obs`` and the critic on ``[obs, privileged]``.

    Takes RecurrentActorCriticPolicy's arguments; the features extractors and ``share_features_extractor`` are
    fixed (two extractors of different keys), and ``shared_lstm`` is refused (the two LSTMs read different inputs).
    """

    def __init__(self, observation_space: spaces.Dict, action_space: spaces.Space, lr_schedule: Any,
                 *args: Any, **kwargs: Any) -> None:
        if kwargs.get("shared_lstm"):
            raise ValueError("FallLstmPolicy's actor and critic read different inputs; shared_lstm is not possible")
        if "hold_live" in getattr(observation_space, "spaces", {}):
            raise ValueError("FallLstmPolicy has no hold action (env.leg_gain_max 0)")
        kwargs.update(features_extractor_class=ObsKeys, features_extractor_kwargs={"keys": ACTOR_KEYS},
                      share_features_extractor=False)
        super().__init__(observation_space, action_space, lr_schedule, *args, **kwargs)
        # the critic's own input: rebuilt here with its width (the parent sizes both on the actor's features)
        self.vf_features_extractor = ObsKeys(observation_space, CRITIC_KEYS)
        vf_dim, hidden = self.vf_features_extractor.features_dim, self.lstm_actor.hidden_size
        if self.lstm_critic is not None:
            self.lstm_critic = nn.LSTM(vf_dim, hidden, num_layers=self.lstm_actor.num_layers, **self.lstm_kwargs)
        else:
            self.critic = nn.Linear(vf_dim, hidden)
        self.optimizer = self.optimizer_class(self.parameters(), lr=lr_schedule(1), **self.optimizer_kwargs)

    @property
    def state(self) -> RecurrentState:
        """The actor's recurrent state, as the deployment network carries it."""
        return RecurrentState(self.lstm_actor.num_layers, self.lstm_actor.hidden_size)


class FallRecurrentPPO(RecurrentPPO):
    """RecurrentPPO whose update runs with ``train_threads`` torch threads (0: one per core), as FallPPO's does."""

    def __init__(self, *args: Any, train_threads: int = 1, **kwargs: Any) -> None:
        self.train_threads = int(train_threads)
        super().__init__(*args, **kwargs)

    def train(self) -> None:
        with_threads(self.train_threads, super().train)


class RecurrentDeployment(nn.Module):
    """The deployment network of a :class:`FallLstmPolicy`: (raw history (B, H, n_obs), h, c) → (deterministic
    action in [-1, 1] (B, n_act), h', c'). Reads the history's last row, the current observation, normalised as
    in training; h and c are (n_layers, B, hidden), zero at the takeover."""

    def __init__(self, policy: FallLstmPolicy, obs_norm: nn.Module | None = None) -> None:
        super().__init__()
        # copies: the exported network is frozen and independent of further training
        self.lstm = copy.deepcopy(policy.lstm_actor)
        self.actor = copy.deepcopy(policy.mlp_extractor.policy_net)
        self.action_net = copy.deepcopy(policy.action_net)
        self.obs_norm = obs_norm if obs_norm is not None else nn.Identity()
        self.state = policy.state

    def forward(self, history: th.Tensor, h: th.Tensor, c: th.Tensor) -> tuple[th.Tensor, th.Tensor, th.Tensor]:
        obs = self.obs_norm(history[:, -1])
        out, (h, c) = self.lstm(obs.unsqueeze(0), (h, c))
        return th.clamp(self.action_net(self.actor(out[0])), -1.0, 1.0), h, c

    def initial_state(self, batch: int = 1) -> tuple[th.Tensor, th.Tensor]:
        """(h, c) at the takeover: zeros, as every training episode starts."""
        h, c = self.state.zeros(batch)
        return th.as_tensor(h), th.as_tensor(c)


def recurrent_deployment(policy: FallLstmPolicy, obs_rms: dict[str, Any] | None = None, clip_obs: float = 10.0,
                         epsilon: float = 1e-8) -> RecurrentDeployment:
    """The deployment network, VecNormalize's ``obs_rms["obs"]`` folded in."""
    norm = None if obs_rms is None else Normalizer(obs_rms["obs"].mean, obs_rms["obs"].var, clip_obs, epsilon)
    return RecurrentDeployment(policy, norm).to("cpu").eval()
