"""Table II of the paper as functions of the training progress p ∈ [0, 1], and the callback that sets p.

The callback reaches the base envs through ``env_method("set_progress", p)``: ``set_attr`` would only
set the attribute on the outermost wrapper.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback

from g1fall.bench.scenarios import DEFAULT_PUSH_DURATION, DEFAULT_PUSH_PROFILE
from g1fall.sim.robot import BREAKABLE, JOINT_NAMES, PUSH_BODIES

# training pushes last U(0.5, 1.5) × the benchmark's push duration, with the benchmark's force profile
PUSH_DURATION_RANGE = (round(0.5 * DEFAULT_PUSH_DURATION, 6), round(1.5 * DEFAULT_PUSH_DURATION, 6))
PUSH_FORCE_START = (50.0, 350.0)  # N: Table II's push magnitude range at p = 0 ...
PUSH_FORCE_END = (150.0, 850.0)  # ... and at p = 1


@dataclass
class CurriculumConfig:
    """Settings of the task distribution (from the YAML ``curriculum:`` block)."""

    enabled: bool = True  # False: p stays at 1 (the hardest distribution) from the start
    progress_fraction: float = 0.5  # p reaches 1 after this fraction of the training steps
    break_prob: float = 0.5  # share of episodes whose event is an actuator failure instead of a push
    push_duration: tuple[float, float] = PUSH_DURATION_RANGE  # s, uniform, around the benchmark's duration
    # N: the push magnitude range at p = 1 (the range runs linearly from Table II's p = 0 range to it); another range
    # than Table II's trains more (or only) on the pushes a deployed walker cannot ride out
    push_force: tuple[float, float] = PUSH_FORCE_END
    # the benchmark's push profile (g1fall.sim.robot.PUSH_PROFILES); not a YAML key: it follows the benchmark
    push_profile: str = DEFAULT_PUSH_PROFILE
    event_time: tuple[float, float] = (0.1, 0.4)  # s after the episode start, uniform
    walk_start_prob: float = 0.5  # share of episodes starting from recorded walker states
    # share of episodes taken over as deployed: the walker (standing or walking) keeps control through the event
    # until the fall detector fires, then the policy takes over with the walker's last 10 observations; an event
    # the walker rides out for late_takeover_max s gives an ordinary episode instead
    late_takeover_prob: float = 0.0
    late_takeover_max: float = 1.0  # s after the event
    # who holds from the event until the takeover: "walker" (until the fall detector fires: --trigger detector) or
    # "dpc", DPC's stiff hold until the hold's release rule (hyperparams/release.yml) fires: --trigger hold; or
    # "gate", the fault gate's hold (hyperparams/hold_gate.yml): only the failures it holds, at the walks it holds
    # at, DPC's stiff hold until the gate's release rule fires, as a gated policy meets them in the benchmark
    late_takeover_holder: str = "walker"
    # the usual domain randomisation beside Table II
    friction: tuple[float, float] = (0.5, 1.0)
    torso_mass_offset: tuple[float, float] = (-1.0, 2.0)  # kg added to torso_link
    gain_scale: tuple[float, float] = (0.9, 1.1)  # multiplies the fall-protection PD gains
    latency_steps: tuple[int, int] = (0, 2)  # physics steps (5 ms) the new target is late, uniform int


def _idx(name: str) -> int:
    return JOINT_NAMES.index(name)


def initial_dof(rng: np.random.Generator, p: float, q0: np.ndarray) -> np.ndarray:
    """Initial joint positions: U(0.8 q0, 1.2 q0), then Table II's extra waist/shoulder/elbow ranges."""
    lo, hi = np.minimum(0.8 * q0, 1.2 * q0), np.maximum(0.8 * q0, 1.2 * q0)
    q = rng.uniform(lo, hi)
    q[_idx("waist_pitch")] = rng.uniform(-0.5, 0.5)
    q[_idx("waist_roll")] = rng.uniform(-0.5, 0.5)
    q[_idx("waist_yaw")] = rng.uniform(-(p + 0.2), p + 0.2)
    for side in ("left", "right"):
        sign = 1.0 if side == "left" else -1.0  # the right shoulder rolls the other way
        q[_idx(f"{side}_shoulder_pitch")] = rng.uniform(-(p + 0.4), p + 0.4)
        q[_idx(f"{side}_shoulder_roll")] = sign * rng.uniform(0.15, 1.3 * p + 0.15)
        q[_idx(f"{side}_elbow")] = rng.uniform(-0.1 - 0.3 * p, 0.1 + 0.6 * p)
    return q


def root_velocity_range(p: float) -> tuple[float, float]:
    """v_x, v_y ~ U(−0.1 − 0.25p, 0.1 + 0.25p)."""
    return -0.1 - 0.25 * p, 0.1 + 0.25 * p


def push_magnitude_range(p: float, end: tuple[float, float] = PUSH_FORCE_END) -> tuple[float, float]:
    """U(50 + 100p, 350 + 500p) N (Table II); with another ``end`` (the range at p = 1, ``push_force``) the range
    runs linearly from Table II's (50, 350) at p = 0 to it."""
    (lo0, hi0), (lo1, hi1) = PUSH_FORCE_START, end
    return lo0 + (lo1 - lo0) * p, hi0 + (hi1 - hi0) * p


def sample_push(rng: np.random.Generator, p: float,
                end: tuple[float, float] = PUSH_FORCE_END) -> tuple[str, float, float]:
    """(body, magnitude N, direction rad): body U{head, torso, pelvis}, magnitude U(push_magnitude_range(p, end)),
    direction U(−π, π)."""
    body = PUSH_BODIES[int(rng.integers(len(PUSH_BODIES)))]
    return body, float(rng.uniform(*push_magnitude_range(p, end))), float(rng.uniform(-np.pi, np.pi))


def sample_broken(rng: np.random.Generator) -> str:
    """U{hip yaw, hip roll, hip pitch, knee, ankle roll, ankle pitch} of either leg."""
    return BREAKABLE[int(rng.integers(len(BREAKABLE)))]


class CurriculumCallback(BaseCallback):
    """Raises p linearly from 0 to 1 over ``progress_fraction`` of the run, in every worker env."""

    def __init__(self, total_timesteps: int, cfg: CurriculumConfig, verbose: int = 0):
        super().__init__(verbose)
        self.total = max(1, total_timesteps)
        self.cfg = cfg
        self.p = 0.0

    def progress(self) -> float:
        if not self.cfg.enabled:
            return 1.0
        return float(min(1.0, self.num_timesteps / (self.cfg.progress_fraction * self.total)))

    def _on_rollout_start(self) -> None:
        self.p = self.progress()
        self.training_env.env_method("set_progress", self.p)
        self.logger.record("curriculum/p", self.p)

    def _on_step(self) -> bool:
        return True
