"""The paper's nine reward terms (Table I) plus two of ours, one function each, named after what it penalises.

Every function takes a :class:`RewardState` and returns a non-negative penalty; the weight (negative,
as in the paper) comes from the YAML config and a zero weight switches the term off. The step reward is
``dt · Σ weight · term`` (legged_gym's convention, dt = 0.02 s). How the table's ambiguities are
resolved is written next to each term and in the README ("Rewards"). ``motion_energy`` is not in the
paper's table: it adds the benchmark's motion-energy metric itself as a penalty, off unless a config gives
it a weight (README, "Training experiments": the paper's terms leave that metric flat). ``motion_energy_peak``
is not either: the benchmark takes each body's energy at its peak (the top 5 % of the window), which a per-step
sum weighs by duration; its episode sum is each body's peak energy. ``contact_force_peak`` is the same for the
contact-force metric: its episode sum is Σ_bodies max_t ‖c_b‖, linear in each body's peak as the metric is, where
``body_contact`` squares the forces and so prefers spreading one impact over several bodies.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from g1fall.sim.robot import SOFT_LIMIT

# Table I. Keys are the names used in hyperparams/ppo.yml.
PAPER_WEIGHTS: dict[str, float] = {
    "root_velocity": -1.03125,
    "critical_contact": -0.02,
    "body_contact": -0.001,
    "actuation_impulse": -7.25,
    "dof_pos_limits": -29.0,
    "torque_limits": -24.65,
    "torques": -2.9e-3,
    "action_rate": -2.0 / 3.0 * 1e-2,
    "dof_acc": -2e-4,
}
CRITICAL_FORCE_FLOOR = 10.0  # N: max(‖c_cb‖, 10) of the table


@dataclass
class RewardState:
    """What the reward terms read after one 50 Hz policy step."""

    root_lin_vel: np.ndarray  # (3,) pelvis linear velocity, world frame
    contact_force: np.ndarray  # (bodies,) peak ‖contact force‖ over the step's physics steps, push excluded
    body_weight: np.ndarray  # (bodies,) per-body weight of the all-bodies contact term
    critical: np.ndarray  # indices of head/torso (one body: torso_link) and pelvis
    q: np.ndarray  # (29,)
    qd: np.ndarray  # (29,)
    qd_prev: np.ndarray  # (29,) joint velocity one policy step earlier
    q_low: np.ndarray  # (29,) soft lower limit q_l
    q_high: np.ndarray  # (29,) soft upper limit q_u
    torque: np.ndarray  # (29,) applied PD torque (clipped at the effort limit, 0 if broken), last physics step
    torque_limit: np.ndarray  # (29,) τ_u, the effort limit
    action: np.ndarray  # (29,)
    action_prev: np.ndarray  # (29,)
    body_energy: np.ndarray | None = None  # (bodies,) ½ m ‖v_com‖² per body, as in the benchmark metric
    energy_peak: np.ndarray | None = None  # (bodies,) the largest body_energy of the episode's earlier steps
    contact_peak: np.ndarray | None = None  # (bodies,) the largest contact_force of the episode's earlier steps


def root_velocity(s: RewardState) -> float:
    """‖v_root‖²."""
    return float(s.root_lin_vel @ s.root_lin_vel)


def critical_contact(s: RewardState) -> float:
    """max(‖c_cb‖, 10) − 10: the table's max(‖c_cb‖, 10) without its constant 10 N offset.

    c_cb stacks the forces on head+torso (one body) and pelvis; below 10 N nothing is penalised, and
    dropping the constant changes no optimal policy in fixed-length episodes.
    """
    c = s.contact_force[s.critical]
    return max(math.sqrt(c @ c), CRITICAL_FORCE_FLOOR) - CRITICAL_FORCE_FLOOR


def body_contact(s: RewardState) -> float:
    """‖w_bodies × c_bodies‖², ankles down-weighted (standing contact), the wrists weighted by
    ``env.wrist_contact_weight``."""
    wc = s.body_weight * s.contact_force
    return float(wc @ wc)


def actuation_impulse(s: RewardState) -> float:
    """𝕀(q ≥ q_u)·max(q̇, 0)² + 𝕀(q ≤ q_l)·min(q̇, 0)², summed over joints."""
    up = np.where(s.q >= s.q_high, np.maximum(s.qd, 0.0), 0.0)
    low = np.where(s.q <= s.q_low, np.minimum(s.qd, 0.0), 0.0)
    return float(up @ up + low @ low)


def dof_pos_limits(s: RewardState) -> float:
    """−min(q − q_l, 0) + max(q − q_u, 0), summed over joints."""
    return float(np.sum(-np.minimum(s.q - s.q_low, 0.0) + np.maximum(s.q - s.q_high, 0.0)))


def torque_limits(s: RewardState) -> float:
    """max(|τ|/τ_u − 0.95, 0), summed over joints.

    The table prints min(·, 0), which with its negative weight would reward torque below 95 % of the
    limit and never penalise exceeding it; max is what the remark ("out-of-limit driving torque") means.
    τ is the applied torque, clipped at the limit as in legged_gym, so the term penalises running a motor
    in its last 5 % (at most 0.05 per joint). The commanded, unclipped torque made it dominate the return
    (−4,600 of −16,800 per episode at the start of training).
    """
    return float(np.sum(np.maximum(np.abs(s.torque) / s.torque_limit - SOFT_LIMIT, 0.0)))


def torques(s: RewardState) -> float:
    """τ², summed over joints (applied torque)."""
    return float(s.torque @ s.torque)


def action_rate(s: RewardState) -> float:
    """‖a_t − a_{t−1}‖₂ (a norm, as printed, not its square)."""
    d = s.action - s.action_prev
    return math.sqrt(d @ d)


def dof_acc(s: RewardState) -> float:
    """‖q̇_t − q̇_{t−1}‖² over one policy step (a difference, as printed, not divided by dt)."""
    d = s.qd - s.qd_prev
    return float(d @ d)


def motion_energy(s: RewardState) -> float:
    """Σ_bodies ½ m ‖v_com‖² (J): the robot's translational kinetic energy, the benchmark's motion energy
    summed over bodies. Not in the paper's table; falling lower and slower is what lowers it."""
    return float(np.sum(s.body_energy))


def motion_energy_peak(s: RewardState) -> float:
    """Σ_bodies max(e_b − peak_b, 0) (J): how far this step raises each body's episode peak of ½ m ‖v_com‖².

    Summed over an episode it telescopes to Σ_bodies max_t e_b: the benchmark metric's per-body peak (its top
    5 %), where ``motion_energy`` integrates over time and so barely sees a light arm's brief swing, which the
    metric counts as much as the torso's fall. Not in the paper's table; the env keeps ``energy_peak``."""
    return float(np.sum(np.maximum(s.body_energy - s.energy_peak, 0.0)))


def contact_force_peak(s: RewardState) -> float:
    """Σ_bodies max(‖c_b‖ − peak_b, 0) (N): how far this step raises each body's episode peak contact force.

    Summed over an episode it telescopes to Σ_bodies max_t ‖c_b‖, every body counted fully (the ankles too), as
    the benchmark's contact force (each body's top 5 %, averaged over bodies) counts them. Not in the paper's table."""
    return float(np.sum(np.maximum(s.contact_force - s.contact_peak, 0.0)))


TERMS: dict[str, Callable[[RewardState], float]] = {
    "root_velocity": root_velocity,
    "critical_contact": critical_contact,
    "body_contact": body_contact,
    "actuation_impulse": actuation_impulse,
    "dof_pos_limits": dof_pos_limits,
    "torque_limits": torque_limits,
    "torques": torques,
    "action_rate": action_rate,
    "dof_acc": dof_acc,
    "motion_energy": motion_energy,
    "motion_energy_peak": motion_energy_peak,
    "contact_force_peak": contact_force_peak,
}


def validate_weights(weights: dict[str, float]) -> None:
    for name, value in weights.items():
        if name not in TERMS:
            raise ValueError(f"unknown reward term '{name}'; accepted: {', '.join(TERMS)}")
        if not isinstance(value, (int, float)) or isinstance(value, bool):
            raise ValueError(f"reward weight '{name}' must be a number, got {value!r}")


def active_terms(weights: dict[str, float]) -> tuple[tuple[str, Callable[[RewardState], float], float], ...]:
    """(name, term, weight) of every term with a non-zero weight: resolved once, used every step."""
    return tuple((name, TERMS[name], float(w)) for name, w in weights.items() if w != 0.0)


def compute(
    s: RewardState, weights: dict[str, float] | tuple, dt: float
) -> tuple[float, dict[str, float]]:
    """Total step reward and the weighted, dt-scaled value of every active term.

    ``weights`` is a name → weight mapping or, in the env's hot loop, the :func:`active_terms` of one.
    """
    active = active_terms(weights) if isinstance(weights, dict) else weights
    terms = {name: dt * w * term(s) for name, term, w in active}
    return float(sum(terms.values())), terms
