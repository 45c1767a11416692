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
do not apply here. The LCP penalty (``lcp.enabled``) is taken on what deploys, one tick of the LSTM: ‖∂ log π(a_t |
o_t, h_{t−1}, c_{t−1}) / ∂o_t‖² with the state before the tick held fixed (:func:`lcp_penalty`), so that it bounds
how much one new observation moves the action, as FallPPO's bounds it for the history's network; its gradient
trains the actor's LSTM and MLP. The deployment network
(:class:`RecurrentDeployment`) takes the robot's observation history, reads its last row, and carries the
state as explicit inputs and outputs (:class:`g1fall.contract.RecurrentState`).
"""

from __future__ import annotations

import copy
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
import torch as th
from gymnasium import spaces
from sb3_contrib import RecurrentPPO
from sb3_contrib.common.recurrent.policies import RecurrentActorCriticPolicy
from sb3_contrib.common.recurrent.type_aliases import RNNStates
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from torch import nn

from g1fall.contract import RecurrentState
from g1fall.learn.algo import LCPParams, record_update, with_threads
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

    @staticmethod
    def _process_sequence(features: th.Tensor, lstm_states: tuple[th.Tensor, th.Tensor], episode_starts: th.Tensor,
                          lstm: nn.LSTM) -> tuple[th.Tensor, tuple[th.Tensor, th.Tensor]]:
        """RecurrentActorCriticPolicy's LSTM pass in one call of ``lstm`` where every episode start falls on a
        sequence's first tick, which is how the rollout buffer cuts its sequences (at every episode start; the
        padding after a sequence's end never starts one) and how collection steps (one tick per env): the reset
        of the states before the call is then the reset the per-tick loop would do. Anything else goes through
        sb3-contrib's per-tick loop."""
        n_seq = lstm_states[0].shape[1]
        starts = episode_starts.reshape((n_seq, -1)).swapaxes(0, 1)
        if th.any(starts[1:] != 0.0):
            return RecurrentActorCriticPolicy._process_sequence(features, lstm_states, episode_starts, lstm)
        keep = (1.0 - starts[0]).view(1, n_seq, 1)
        sequence = features.reshape((n_seq, -1, lstm.input_size)).swapaxes(0, 1)
        output, states = lstm(sequence, (keep * lstm_states[0], keep * lstm_states[1]))
        return th.flatten(output.transpose(0, 1), start_dim=0, end_dim=1), states


def tick_states(policy: FallLstmPolicy, obs: dict[str, th.Tensor], lstm_states: RNNStates,
                episode_starts: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
    """The actor LSTM's state (h, c) before each tick of a minibatch of padded sequences, in the minibatch's order
    ((n_layers, batch, hidden) each), reset where an episode starts, as RecurrentPPO's forward pass computes it;
    without gradient (the penalty holds the state fixed)."""
    lstm = policy.lstm_actor
    h, c = lstm_states.pi
    n_seq = h.shape[1]
    with th.no_grad():
        features = policy.pi_features_extractor(obs).reshape(n_seq, -1, lstm.input_size).swapaxes(0, 1)
        starts = episode_starts.reshape(n_seq, -1).swapaxes(0, 1)
        if lstm.num_layers == 1 and lstm.bias and not th.any(starts[1:] != 0.0):
            hs, cs = _one_layer_states(lstm, features, starts[0], h, c)
        else:
            hs, cs = _per_tick_states(lstm, features, starts, h, c)
    # (T, L, n_seq, H) -> (L, n_seq * T, H): sequence-major, the minibatch's flat order
    return hs.permute(1, 2, 0, 3).flatten(1, 2), cs.permute(1, 2, 0, 3).flatten(1, 2)


def _per_tick_states(lstm: nn.LSTM, features: th.Tensor, starts: th.Tensor, h: th.Tensor, c: th.Tensor
                     ) -> tuple[th.Tensor, th.Tensor]:
    """:func:`tick_states` tick by tick ((T, L, n_seq, H) each): any LSTM, resets anywhere."""
    hs, cs = [], []
    for x, start in zip(features, starts, strict=True):
        keep = (1.0 - start).view(1, -1, 1)
        h, c = keep * h, keep * c
        hs.append(h)
        cs.append(c)
        _, (h, c) = lstm(x.unsqueeze(0), (h, c))
    return th.stack(hs), th.stack(cs)


def _one_layer_states(lstm: nn.LSTM, features: th.Tensor, first_start: th.Tensor, h: th.Tensor, c: th.Tensor
                      ) -> tuple[th.Tensor, th.Tensor]:
    """:func:`tick_states` of a one-layer LSTM whose sequences reset on their first tick only, in one LSTM call:
    its outputs are the h before every next tick, and with them every tick's gates come in one product, which
    leaves the cell state's elementwise recurrence c_t = f_t c_{t−1} + i_t g_t (gate order i, f, g, o)."""
    keep = (1.0 - first_start).view(1, -1, 1)
    h, c = keep * h, keep * c
    out, _ = lstm(features, (h, c))
    h_prev = th.cat([h, out[:-1]])  # (T, n_seq, H)
    gates = (features @ lstm.weight_ih_l0.T + lstm.bias_ih_l0 + h_prev @ lstm.weight_hh_l0.T + lstm.bias_hh_l0)
    i, f, g, _ = gates.chunk(4, dim=-1)
    i, f, g = th.sigmoid(i), th.sigmoid(f), th.tanh(g)
    cs, cell = [], c[0]
    for t in range(features.shape[0]):
        cs.append(cell)
        cell = f[t] * cell + i[t] * g[t]
    return h_prev.unsqueeze(1), th.stack(cs).unsqueeze(1)


def lcp_penalty(policy: FallLstmPolicy, obs: dict[str, th.Tensor], actions: th.Tensor, lstm_states: RNNStates,
                episode_starts: th.Tensor, mask: th.Tensor, subsample: float = 1.0) -> th.Tensor:
    """Mean over the minibatch's real (unpadded) ticks of ‖∂ log π(a_t | o_t, h_{t−1}, c_{t−1}) / ∂o_t‖², the state
    before the tick held fixed: one step of the deployed network, batched over every tick. The graph is kept (the
    penalty is minimised). With ``subsample`` < 1 it is estimated on the first ``ceil(subsample · n)`` real ticks."""
    h, c = tick_states(policy, obs, lstm_states, episode_starts)
    idx = th.nonzero(mask, as_tuple=True)[0]
    idx = idx[: max(1, math.ceil(subsample * idx.numel()))]
    o = obs["obs"][idx].detach().clone().requires_grad_()
    out, _ = policy.lstm_actor(policy.pi_features_extractor({"obs": o}).unsqueeze(0), (h[:, idx], c[:, idx]))
    dist = policy._get_action_dist_from_latent(policy.mlp_extractor.forward_actor(out[0]))
    (grad,) = th.autograd.grad(dist.log_prob(actions[idx]).sum(), o, create_graph=True)
    return grad.pow(2).flatten(1).sum(1).mean()


class FallRecurrentPPO(RecurrentPPO):
    """RecurrentPPO with the LCP penalty (``lcp_enabled``: :func:`lcp_penalty`), its update run with
    ``train_threads`` torch threads (0: one per core), as FallPPO's is. Without the penalty the update is
    sb3-contrib's own ``RecurrentPPO.train``."""

    # sha256 of the source of the RecurrentPPO.train that _train_update follows (sb3-contrib 2.9.2); a test
    # compares the installed sb3-contrib's
    SB3_CONTRIB_TRAIN_SHA256: ClassVar[str] = "0f56ee8be5913454b640ce3041376e167e894c7e92f799727b07a9742fda1432"

    def __init__(self, *args: Any, train_threads: int = 1, lcp_enabled: bool = False,
                 lcp_coef: float = LCPParams.coef, lcp_subsample: float = LCPParams.subsample, **kwargs: Any) -> None:
        self.train_threads = int(train_threads)
        self.lcp_enabled, self.lcp_coef, self.lcp_subsample = bool(lcp_enabled), float(lcp_coef), float(lcp_subsample)
        super().__init__(*args, **kwargs)

    def train(self) -> None:
        with_threads(self.train_threads, self._train_update if self.lcp_enabled else super().train)

    def _train_update(self) -> None:
        """RecurrentPPO.train of sb3-contrib 2.9.2 (continuous actions) with ``lcp_coef · lcp_penalty`` added to
        the loss before the gradient is clipped."""
        self.policy.set_training_mode(True)
        self._update_learning_rate(self.policy.optimizer)
        clip_range = self.clip_range(self._current_progress_remaining)  # type: ignore[operator]
        clip_range_vf = None
        if self.clip_range_vf is not None:
            clip_range_vf = self.clip_range_vf(self._current_progress_remaining)  # type: ignore[operator]
        entropy_losses, pg_losses, value_losses, clip_fractions, lcp_log = [], [], [], [], []
        continue_training = True
        for _ in range(self.n_epochs):
            approx_kl_divs = []
            for rollout_data in self.rollout_buffer.get(self.batch_size):
                actions = rollout_data.actions
                mask = rollout_data.mask > 1e-8
                values, log_prob, entropy = self.policy.evaluate_actions(
                    rollout_data.observations, actions, rollout_data.lstm_states, rollout_data.episode_starts)
                values = values.flatten()
                advantages = rollout_data.advantages
                if self.normalize_advantage:
                    advantages = (advantages - advantages[mask].mean()) / (advantages[mask].std() + 1e-8)
                ratio = th.exp(log_prob - rollout_data.old_log_prob)
                policy_loss = -th.mean(th.min(advantages * ratio,
                                              advantages * th.clamp(ratio, 1 - clip_range, 1 + clip_range))[mask])
                pg_losses.append(policy_loss.item())
                clip_fractions.append(th.mean((th.abs(ratio - 1) > clip_range).float()[mask]).item())
                if self.clip_range_vf is None:
                    values_pred = values
                else:
                    values_pred = rollout_data.old_values + th.clamp(values - rollout_data.old_values,
                                                                     -clip_range_vf, clip_range_vf)
                value_loss = th.mean(((rollout_data.returns - values_pred) ** 2)[mask])
                value_losses.append(value_loss.item())
                entropy_loss = -th.mean(-log_prob[mask]) if entropy is None else -th.mean(entropy[mask])
                entropy_losses.append(entropy_loss.item())
                gp = lcp_penalty(self.policy, rollout_data.observations, actions, rollout_data.lstm_states,
                                 rollout_data.episode_starts, mask, self.lcp_subsample)
                lcp_log.append(gp.item())
                loss = policy_loss + self.ent_coef * entropy_loss + self.vf_coef * value_loss + self.lcp_coef * gp
                with th.no_grad():
                    log_ratio = log_prob - rollout_data.old_log_prob
                    approx_kl_div = th.mean(((th.exp(log_ratio) - 1) - log_ratio)[mask]).cpu().numpy()
                    approx_kl_divs.append(approx_kl_div)
                if self.target_kl is not None and approx_kl_div > 1.5 * self.target_kl:
                    continue_training = False
                    break
                self.policy.optimizer.zero_grad()
                loss.backward()
                th.nn.utils.clip_grad_norm_(self.policy.parameters(), self.max_grad_norm)
                self.policy.optimizer.step()
            self._n_updates += 1
            if not continue_training:
                break

        record_update(self, entropy_losses, pg_losses, value_losses, approx_kl_divs, clip_fractions, loss,
                      clip_range, clip_range_vf)
        self.logger.record("train/lcp_penalty", float(np.mean(lcp_log)) if lcp_log else 0.0)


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
