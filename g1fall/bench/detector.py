"""Online fall detection from proprioception only, at 50 Hz: when to hand control to the fall policy.

On a robot nobody says when the push came. The detector reads the pelvis IMU (projected gravity and
angular velocity) and fires when the pelvis is tilted past ``tilt_max``, or past ``tilt_min`` while
still tilting away at more than ``tilt_rate_min`` — for ``consecutive`` ticks in a row. Thresholds live
in ``hyperparams/detector.yml``.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields
from pathlib import Path

import numpy as np

from g1fall.contract import Actuation, FaultGate
from g1fall.sim.assets import HYPERPARAMS_DIR, read_yaml
from g1fall.sim.robot import CONTROL_DT

DEFAULT_FILE = HYPERPARAMS_DIR / "detector.yml"
# The stiff hold's release rule (``--trigger hold``, and the hold action's after its window): the same keys, tuned
# for DPC's hold after the event rather than for the walker, which tilts more under a push it rides out
RELEASE_FILE = HYPERPARAMS_DIR / "release.yml"
# The shipped policy's fault gate and the rule that ends its stiff hold (g1fall export --hold-gate)
GATE_FILE = HYPERPARAMS_DIR / "hold_gate.yml"


@dataclass(frozen=True)
class DetectorConfig:
    """A detector's (or a release rule's) thresholds. The defaults are the deployed fall detector's,
    ``hyperparams/detector.yml`` (``tests/test_detector.py`` holds the two equal); a rule file that leaves a key out
    gets the default."""

    tilt_max: float = 0.6  # rad: tilted this far is a fall whatever the rate
    tilt_min: float = 0.25  # rad: from here on a fast tilt is a fall
    tilt_rate_min: float = 1.0  # rad/s, tilt angle growing faster than this
    gyro_min: float = 0.0  # rad/s: optional extra condition on ‖ω‖ for the fast-tilt rule (0 = off)
    consecutive: int = 2  # ticks the condition must hold


# key -> (low, high): what each threshold may be (tilts in rad, rates in rad/s, ticks at 50 Hz)
LIMITS = {"tilt_max": (0.0, np.pi), "tilt_min": (0.0, np.pi), "tilt_rate_min": (0.0, 100.0),
          "gyro_min": (0.0, 100.0), "consecutive": (1, 50)}


def load_config(path: Path | str | None = None) -> DetectorConfig:
    """The thresholds of ``path`` (default: hyperparams/detector.yml); ValueError (one line) for a file that is
    not a YAML mapping of known keys to numbers in their :data:`LIMITS` (``consecutive`` an integer)."""
    path = Path(path) if path else DEFAULT_FILE
    return config_of(read_yaml(path, "detector config", ValueError) or {}, path)


def config_of(data: object, path: Path | str) -> DetectorConfig:
    """The thresholds of a mapping read from ``path`` (named in the one-line ValueError for a bad one)."""
    names = [f.name for f in fields(DetectorConfig)]
    if not isinstance(data, dict):
        raise ValueError(f"{path}: expected a mapping of detector keys ({', '.join(names)}), got "
                         f"{type(data).__name__}")
    for key, value in data.items():
        if key not in names:
            raise ValueError(f"unknown detector key '{key}' in {path}; accepted: {', '.join(names)}")
        if not isinstance(value, (int, float)) or isinstance(value, bool):
            raise ValueError(f"detector key '{key}' in {path} must be a number, got {value!r}")
        low, high = LIMITS[key]
        if key == "consecutive" and not isinstance(value, int):
            raise ValueError(f"bad detector key 'consecutive' {value!r} in {path}; accepted: an integer "
                             f"{low}..{high} (ticks at 50 Hz)")
        if not low <= value <= high:  # NaN included
            raise ValueError(f"bad detector key '{key}' {value!r} in {path}; accepted: {low:g} <= {key} <= {high:g}")
    cfg = DetectorConfig(**data)
    if cfg.tilt_min > cfg.tilt_max:
        raise ValueError(f"bad detector keys in {path}: tilt_min {cfg.tilt_min:g} > tilt_max {cfg.tilt_max:g}; "
                         "accepted: tilt_min <= tilt_max")
    return cfg


def load_gate(path: Path | str = GATE_FILE) -> tuple[FaultGate, DetectorConfig]:
    """The fault gate of a YAML file and its release rule: keys ``max_speed`` (m/s), ``release`` (a mapping of the
    detector's keys) and, optionally, ``walker_faults`` (actuator names); ValueError (one line) for a missing or
    malformed file."""
    path = Path(path)
    data = read_yaml(path, "hold gate file", ValueError)
    if not isinstance(data, dict) or not {"max_speed", "release"} <= set(data) <= {"max_speed", "release",
                                                                                   "walker_faults"}:
        got = sorted(data) if isinstance(data, dict) else type(data).__name__
        raise ValueError(f"{path}: expected a mapping of max_speed (m/s), release (the detector's keys) and "
                         f"optionally walker_faults (actuator names), got {got}")
    try:
        faults = data.get("walker_faults")
        gate = FaultGate(data["max_speed"], () if faults is None else faults)  # an empty key: no walker route
    except ValueError as exc:
        raise ValueError(f"{path}: {exc}") from None
    return gate, config_of(data["release"] or {}, f"{path} (release)")


def tilt_of(projected_gravity: np.ndarray) -> float:
    """Angle (rad) between the pelvis z axis and the world's up, from Rᵀ·[0, 0, −1]."""
    return float(np.arccos(np.clip(-projected_gravity[2], -1.0, 1.0)))


class FallDetector:
    """Call :meth:`update` once per 50 Hz tick; it returns True from the tick the fall is detected on."""

    def __init__(self, cfg: DetectorConfig = DetectorConfig()):
        self.cfg = cfg
        self.reset()

    def reset(self) -> None:
        self._prev_tilt: float | None = None
        self._count = 0
        self.triggered = False

    def update(self, projected_gravity: np.ndarray, gyro: np.ndarray) -> bool:
        if self.triggered:
            return True
        c = self.cfg
        tilt = tilt_of(projected_gravity)
        rate = 0.0 if self._prev_tilt is None else (tilt - self._prev_tilt) / CONTROL_DT
        self._prev_tilt = tilt
        fast = tilt > c.tilt_min and rate > c.tilt_rate_min and float(np.linalg.norm(gyro)) >= c.gyro_min
        self._count = self._count + 1 if (tilt > c.tilt_max or fast) else 0
        self.triggered = self._count >= c.consecutive
        return self.triggered

    def observe(self, world) -> bool:
        """Update from a :class:`g1fall.sim.robot.World` (pelvis IMU: projected gravity and body-frame gyro)."""
        return self.update(world.projected_gravity(), world.data.qvel[3:6])


def hold_release(actuation: Actuation, rule: DetectorConfig | None = None) -> FallDetector | None:
    """The release rule of a hold action's hold after its window: ``rule`` (a policy file's own), else
    ``hyperparams/release.yml``'s; None where s alone releases (no hold window)."""
    return FallDetector(rule or load_config(RELEASE_FILE)) if actuation.releases_by_rule else None


def as_dict(cfg: DetectorConfig) -> dict:
    return asdict(cfg)
