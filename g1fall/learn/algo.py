"""FallPPO: SB3's PPO plus the ROA losses (Fu et al. 2022) and the LCP gradient penalty (Chen et al. 2024).

Per minibatch, on top of PPO's loss:
- ROA regulariser ``λ · mean ‖z − sg(ẑ)‖₂``: pulls the privileged latent towards what φ can estimate (encoder only);
- adaptation loss ``mean ‖sg(z) − ẑ‖₂``: trains φ with its own Adam optimizer, separate from the PPO step;
- LCP penalty ``lcp_coef · mean ‖∇_o log π(a|o)‖²`` over the actor's ``obs`` and ``history`` inputs, which
  bounds the policy's Lipschitz constant and so keeps actions smooth. With ``lcp.path: deployed`` it is taken on
  the path that deploys, history → φ → ẑ → actor, on every rollout, and its gradient trains φ as well as the
  actor (φ's own step adds it to the adaptation loss); ``acting`` takes it on the path the rollout was acted
  with, where on the z rollouts the history is never read and φ is never constrained.
Every ``estimate_every``-th iteration the next rollout is acted with ẑ so the policy learns to use the estimate.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3 import PPO
from stable_baselines3.common.policies import BasePolicy
from stable_baselines3.common.type_aliases import PyTorchObs
from stable_baselines3.common.utils import explained_variance
from torch.nn import functional as F

from g1fall.learn.policy import ROAPolicy


@dataclass(frozen=True)
class ROAParams:
    """Regularized Online Adaptation (the YAML ``roa:`` block; FallPPO's ``roa_*`` arguments)."""

    enabled: bool = True
    lambda_start: float = 0.0
    lambda_end: float = 0.1
    delay: float = 0.1  # fraction of training before λ starts to ramp
    ramp: float = 0.4  # fraction of training over which λ ramps to lambda_end
    adaptation_lr: float = 1e-3  # φ's own Adam
    estimate_every: int = 20  # every n-th rollout acts with the adaptation module's estimate ẑ


@dataclass(frozen=True)
class LCPParams:
    """Lipschitz-Constrained Policies gradient penalty (the YAML ``lcp:`` block; FallPPO's ``lcp_*`` arguments)."""

    enabled: bool = True
    coef: float = 0.002
    subsample: float = 1.0  # share of each minibatch the penalty is estimated on
    path: str = "deployed"  # deployed: history → φ → actor on every rollout | acting: the path the rollout acted on


LCP_PATHS = ("deployed", "acting")


def roa_lambda(progress: float, start: float, end: float, delay: float, ramp: float) -> float:
    """λ at training progress in [0, 1]: ``start`` until ``delay``, then linear to ``end`` over ``ramp``."""
    if progress < delay:
        return start
    frac = 1.0 if ramp <= 0 else min(1.0, (progress - delay) / ramp)
    return start + (end - start) * frac


@dataclass(frozen=True)
class LinearDecay:
    """A learning-rate schedule (SB3 calls it with the progress remaining, 1 − steps / ``total``): ``start_lr``
    until env step ``start``, then linear to ``end_lr`` at ``total``. A fine-tune may anneal from its first step,
    so that its last updates move the policy less (annealed so, a fine-tune's checkpoints scattered no less)."""

    start_lr: float
    end_lr: float
    start: int
    total: int

    def __call__(self, progress_remaining: float) -> float:
        step = (1.0 - progress_remaining) * self.total
        frac = min(1.0, max(0.0, (step - self.start) / (self.total - self.start)))
        return self.start_lr + (self.end_lr - self.start_lr) * frac


def with_threads(threads: int, update: Callable[[], None]) -> None:
    """Run a learner's ``update`` with ``threads`` torch threads (0: one per core), the setting restored after: the
    envs idle while the learner updates, so the update may use every core, and collection keeps its own setting."""
    threads = threads or os.cpu_count() or 1
    before = th.get_num_threads()
    if threads != before:
        th.set_num_threads(threads)
    try:
        update()
    finally:
        if threads != before:
            th.set_num_threads(before)


def roa_losses(z: th.Tensor, z_hat: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
    """(regulariser, adaptation loss); stop-gradients route the first to μ only and the second to φ only."""
    regulariser = th.linalg.vector_norm(z - z_hat.detach(), dim=-1).mean()
    adaptation = th.linalg.vector_norm(z.detach() - z_hat, dim=-1).mean()
    return regulariser, adaptation


def _with_input_grads(obs: PyTorchObs) -> tuple[dict[str, th.Tensor], list[th.Tensor]]:
    """A copy of ``obs`` whose actor inputs ``obs`` and ``history`` require gradients, and those inputs."""
    obs = dict(obs)
    inputs = [obs[key].detach().clone().requires_grad_() for key in ("obs", "history")]
    obs["obs"], obs["history"] = inputs
    return obs, inputs


def _gradient_penalty(log_prob: th.Tensor, inputs: list[th.Tensor]) -> th.Tensor:
    """Mean over the batch of ‖∇ log π(a|o)‖² summed over ``inputs``, with the graph kept (it is minimised)."""
    # allow_unused: with ROA the actor acts on z during training, so it does not read the history.
    grads = th.autograd.grad(log_prob.sum(), inputs, create_graph=True, allow_unused=True)
    per_sample = [g.pow(2).flatten(1).sum(1) for g in grads if g is not None]
    return th.stack(per_sample).sum(0).mean() if per_sample else th.zeros((), device=log_prob.device)


def evaluate_with_lcp(
    policy: ROAPolicy, obs: PyTorchObs, actions: th.Tensor, enabled: bool = True, subsample: float = 1.0,
    path: str = LCPParams.path,
) -> tuple[th.Tensor, th.Tensor, th.Tensor | None, th.Tensor]:
    """``policy.evaluate_actions`` plus the LCP penalty.

    Returns (values, log_prob, entropy, gp), gp = mean over the batch of ‖∇ log π(a|o)‖² summed over the
    actor's ``obs`` and ``history`` inputs (zero, without graph, when disabled). ``path`` picks the policy the
    penalty is taken on: ``deployed`` (the actor on φ's estimate ẑ, what the exported network computes) or
    ``acting`` (the latent the rollout was acted with). Where both are one path (a ẑ rollout, or no ROA) one
    forward pass serves the PPO loss and the penalty. With ``subsample`` < 1 gp is estimated on the first
    ``ceil(subsample · batch)`` samples of the minibatch, itself a random draw from the rollout: the same
    expectation for less double-backward work (benchmarks/train_speed.py measures it; off by default).
    """
    if path not in LCP_PATHS:
        raise ValueError(f"unknown LCP path '{path}'; accepted: {', '.join(LCP_PATHS)}")
    if not enabled:
        values, log_prob, entropy = policy.evaluate_actions(obs, actions)
        return values, log_prob, entropy, th.zeros((), device=log_prob.device)
    k = max(1, math.ceil(subsample * actions.shape[0]))
    separate = path == "deployed" and policy.use_roa and not policy.use_estimate
    if k >= actions.shape[0] and not separate:  # one forward pass serves the PPO loss and the penalty
        obs, inputs = _with_input_grads(obs)
        values, log_prob, entropy = policy.evaluate_actions(obs, actions)
        return values, log_prob, entropy, _gradient_penalty(log_prob, inputs)
    values, log_prob, entropy = policy.evaluate_actions(obs, actions)
    sub, inputs = _with_input_grads({key: value[:k] for key, value in obs.items()})
    sub_log_prob = policy.deployed_log_prob(sub, actions[:k]) if separate else policy.evaluate_actions(
        sub, actions[:k])[1]
    return values, log_prob, entropy, _gradient_penalty(sub_log_prob, inputs)


def record_update(model: Any, entropy_losses: list, pg_losses: list, value_losses: list, approx_kl_divs: list,
                  clip_fractions: list, loss: th.Tensor, clip_range: float, clip_range_vf: float | None) -> None:
    """What SB3's PPO.train logs after an update (FallPPO's and FallRecurrentPPO's updates follow it)."""
    explained_var = explained_variance(model.rollout_buffer.values.flatten(), model.rollout_buffer.returns.flatten())
    record = model.logger.record
    record("train/entropy_loss", np.mean(entropy_losses))
    record("train/policy_gradient_loss", np.mean(pg_losses))
    record("train/value_loss", np.mean(value_losses))
    record("train/approx_kl", np.mean(approx_kl_divs))
    record("train/clip_fraction", np.mean(clip_fractions))
    record("train/loss", loss.item())
    record("train/explained_variance", explained_var)
    if hasattr(model.policy, "log_std"):
        record("train/std", th.exp(model.policy.log_std).mean().item())
    record("train/n_updates", model._n_updates, exclude="tensorboard")
    record("train/clip_range", clip_range)
    if clip_range_vf is not None:
        record("train/clip_range_vf", clip_range_vf)


class FallPPO(PPO):
    """PPO for :class:`~g1fall.learn.policy.ROAPolicy` with the ROA losses and the LCP penalty (see module docstring).

    :param roa_enabled: add the ROA regulariser, train φ and act with ẑ every ``estimate_every`` iterations.
    :param roa_lambda_start: λ at the start of the schedule (see :func:`roa_lambda`).
    :param roa_lambda_end: λ at the end of its ramp.
    :param roa_delay: fraction of the total training progress before λ starts to ramp.
    :param roa_ramp: fraction of the total training progress over which λ ramps to ``roa_lambda_end``.
    :param adaptation_lr: learning rate of φ's own Adam optimizer.
    :param estimate_every: after every Nth iteration the next rollout acts with ẑ (0 disables).
    :param lcp_enabled: whether the LCP gradient penalty is added.
    :param lcp_coef: the penalty's weight.
    :param lcp_subsample: share of each minibatch the LCP penalty is estimated on (1: all of it).
    :param lcp_path: ``deployed`` (history → φ → actor, on every rollout; its gradient reaches φ) or ``acting``.
    :param train_threads: torch threads during :meth:`train` (0: one per core). The envs idle while the
        learner updates, so the update may use every core; collection keeps the process's own setting.
    """

    policy: ROAPolicy
    policy_aliases: ClassVar[dict[str, type[BasePolicy]]] = {**PPO.policy_aliases, "ROAPolicy": ROAPolicy}

    def __init__(
        self,
        policy: str | type[ROAPolicy],
        env: Any,
        *args: Any,
        roa_enabled: bool = ROAParams.enabled,
        roa_lambda_start: float = ROAParams.lambda_start,
        roa_lambda_end: float = ROAParams.lambda_end,
        roa_delay: float = ROAParams.delay,
        roa_ramp: float = ROAParams.ramp,
        adaptation_lr: float = ROAParams.adaptation_lr,
        estimate_every: int = ROAParams.estimate_every,
        lcp_enabled: bool = LCPParams.enabled,
        lcp_coef: float = LCPParams.coef,
        lcp_subsample: float = LCPParams.subsample,
        lcp_path: str = LCPParams.path,
        train_threads: int = 1,
        _init_setup_model: bool = True,
        **kwargs: Any,
    ) -> None:
        super().__init__(policy, env, *args, _init_setup_model=False, **kwargs)
        self.roa_enabled = bool(roa_enabled)
        self.roa_lambda_start = float(roa_lambda_start)
        self.roa_lambda_end = float(roa_lambda_end)
        self.roa_delay = float(roa_delay)
        self.roa_ramp = float(roa_ramp)
        self.adaptation_lr = float(adaptation_lr)
        self.estimate_every = int(estimate_every)
        self.lcp_enabled = bool(lcp_enabled)
        self.lcp_coef = float(lcp_coef)
        self.lcp_subsample = float(lcp_subsample)
        if lcp_path not in LCP_PATHS:
            raise ValueError(f"unknown LCP path '{lcp_path}'; accepted: {', '.join(LCP_PATHS)}")
        self.lcp_path = str(lcp_path)
        self.train_threads = int(train_threads)
        self._train_iterations = 0
        self.adaptation_optimizer: th.optim.Optimizer | None = None
        if _init_setup_model:
            self._setup_model()

    def _setup_model(self) -> None:
        super()._setup_model()
        if not isinstance(self.policy, ROAPolicy):
            raise TypeError(f"FallPPO needs g1fall.learn.policy.ROAPolicy, got {type(self.policy).__name__}")
        # Built here (not in __init__) so that load(), which calls _setup_model(), recreates it before restoring it.
        params = self.policy.adaptation_parameters()
        self.adaptation_optimizer = th.optim.Adam(params, lr=self.adaptation_lr) if params else None

    def _get_torch_save_params(self) -> tuple[list[str], list[str]]:
        state_dicts, variables = super()._get_torch_save_params()
        if self.adaptation_optimizer is not None:
            state_dicts.append("adaptation_optimizer")
        return state_dicts, variables

    @property
    def roa_active(self) -> bool:
        """ROA terms apply only when enabled here and the policy has μ and φ."""
        return self.roa_enabled and self.policy.use_roa

    def current_roa_lambda(self) -> float:
        """λ at the current training progress (1 − progress remaining)."""
        progress = 1.0 - self._current_progress_remaining
        return roa_lambda(progress, self.roa_lambda_start, self.roa_lambda_end, self.roa_delay, self.roa_ramp)

    def train(self) -> None:
        """:meth:`_train_update` with ``train_threads`` torch threads."""
        with_threads(self.train_threads, self._train_update)

    # sha256 of the source of the PPO.train this loop follows (SB3 2.9.2); a test compares the installed SB3's
    SB3_PPO_TRAIN_SHA256: ClassVar[str] = "7c8d09940123242f0ac401c5ec2cc858b8bf3339f571c222382f048ffd8306ae"

    def _train_update(self) -> None:
        """PPO.train of SB3 2.9.2 with the ROA regulariser, φ's separate step and the LCP penalty added."""
        self.policy.set_training_mode(True)
        self._update_learning_rate(self.policy.optimizer)
        clip_range = self.clip_range(self._current_progress_remaining)  # type: ignore[operator]
        clip_range_vf = None
        if self.clip_range_vf is not None:
            clip_range_vf = self.clip_range_vf(self._current_progress_remaining)  # type: ignore[operator]
        roa = self.roa_active
        roa_lam = self.current_roa_lambda() if roa else 0.0
        main_params = list(self.policy.main_parameters())
        adapt_params = self.policy.adaptation_parameters()

        entropy_losses, pg_losses, value_losses, clip_fractions = [], [], [], []
        roa_losses_log, adapt_losses_log, lcp_log = [], [], []

        continue_training = True
        for epoch in range(self.n_epochs):
            approx_kl_divs = []
            for rollout_data in self.rollout_buffer.get(self.batch_size):
                actions = rollout_data.actions
                if isinstance(self.action_space, spaces.Discrete):
                    actions = rollout_data.actions.long().flatten()

                values, log_prob, entropy, gp = evaluate_with_lcp(
                    self.policy, rollout_data.observations, actions, enabled=self.lcp_enabled,
                    subsample=self.lcp_subsample, path=self.lcp_path,
                )
                values = values.flatten()
                advantages = rollout_data.advantages
                if self.normalize_advantage and len(advantages) > 1:
                    advantages = (advantages - advantages.mean()) / (advantages.std() + 1e-8)

                ratio = th.exp(log_prob - rollout_data.old_log_prob)
                policy_loss_1 = advantages * ratio
                policy_loss_2 = advantages * th.clamp(ratio, 1 - clip_range, 1 + clip_range)
                policy_loss = -th.min(policy_loss_1, policy_loss_2).mean()
                pg_losses.append(policy_loss.item())
                clip_fractions.append(th.mean((th.abs(ratio - 1) > clip_range).float()).item())

                if self.clip_range_vf is None:
                    values_pred = values
                else:
                    values_pred = rollout_data.old_values + th.clamp(
                        values - rollout_data.old_values, -clip_range_vf, clip_range_vf
                    )
                value_loss = F.mse_loss(rollout_data.returns, values_pred)
                value_losses.append(value_loss.item())

                entropy_loss = -th.mean(-log_prob) if entropy is None else -th.mean(entropy)
                entropy_losses.append(entropy_loss.item())

                loss = policy_loss + self.ent_coef * entropy_loss + self.vf_coef * value_loss
                if self.lcp_enabled:
                    loss = loss + self.lcp_coef * gp
                    lcp_log.append(gp.item())
                adapt_loss = None
                if roa:
                    z, z_hat = self.policy.latents(rollout_data.observations)
                    roa_loss, adapt_loss = roa_losses(z, z_hat)
                    loss = loss + roa_lam * roa_loss
                    roa_losses_log.append(roa_loss.item())
                    adapt_losses_log.append(adapt_loss.item())

                with th.no_grad():
                    log_ratio = log_prob - rollout_data.old_log_prob
                    approx_kl_div = th.mean((th.exp(log_ratio) - 1) - log_ratio).cpu().numpy()
                    approx_kl_divs.append(approx_kl_div)

                if self.target_kl is not None and approx_kl_div > 1.5 * self.target_kl:
                    continue_training = False
                    if self.verbose >= 1:
                        print(f"Early stopping at step {epoch} due to reaching max kl: {approx_kl_div:.2f}")
                    break

                # The penalty's share of φ's gradient, taken apart so that the PPO loss itself never trains φ.
                lcp_phi_grads = None
                if self.lcp_enabled and self.lcp_path == "deployed" and adapt_loss is not None and gp.requires_grad:
                    lcp_phi_grads = th.autograd.grad(self.lcp_coef * gp, adapt_params, retain_graph=True,
                                                     allow_unused=True)

                # PPO step over everything but φ (the main optimizer does not hold φ's parameters).
                self.policy.optimizer.zero_grad()
                loss.backward()
                th.nn.utils.clip_grad_norm_(main_params, self.max_grad_norm)
                self.policy.optimizer.step()

                # φ's own supervised step; its zero_grad also drops anything the PPO backward left on φ.
                if adapt_loss is not None and self.adaptation_optimizer is not None:
                    self.adaptation_optimizer.zero_grad()
                    adapt_loss.backward()
                    for param, grad in zip(adapt_params, lcp_phi_grads or ()):
                        if grad is not None:
                            param.grad = grad if param.grad is None else param.grad + grad
                    th.nn.utils.clip_grad_norm_(adapt_params, self.max_grad_norm)
                    self.adaptation_optimizer.step()

            self._n_updates += 1
            if not continue_training:
                break

        record_update(self, entropy_losses, pg_losses, value_losses, approx_kl_divs, clip_fractions, loss,
                      clip_range, clip_range_vf)
        # Absent terms are logged as 0 so that every run has the same columns.
        self.logger.record("train/roa_loss", float(np.mean(roa_losses_log)) if roa_losses_log else 0.0)
        self.logger.record("train/roa_lambda", roa_lam)
        self.logger.record("train/adaptation_loss", float(np.mean(adapt_losses_log)) if adapt_losses_log else 0.0)
        self.logger.record("train/lcp_penalty", float(np.mean(lcp_log)) if lcp_log else 0.0)
        self.logger.record("train/use_estimate", float(self.policy.use_estimate))  # how this rollout was acted

        self._train_iterations += 1
        self.policy.use_estimate = roa and self.estimate_every > 0 and self._train_iterations % self.estimate_every == 0
