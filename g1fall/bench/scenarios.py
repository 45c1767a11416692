"""The paper's three benchmark scenarios as plain dataclasses, with user overrides.

- ``stance-push``: 350/550/750 N × 8 directions × {head, torso, pelvis} = 72 configs;
- ``walk-push``: 750 N × 8 directions × 3 bodies × {0.15, 0.4, 0.75} m/s = 72 configs;
- ``walk-break``: left {ankle roll, ankle pitch, knee, hip roll, hip pitch, hip yaw} × 3 speeds = 18.

Timing of one rollout (README, "Scenarios"): the walker holds (stance, zero command) or walks (walk
scenarios, calibrated command) until the event, which comes at a random 50 Hz tick in
``[pre_event, pre_event + event_jitter]``; from the event the algorithm under test is in control and
``window`` seconds are recorded at 200 Hz.
"""

from __future__ import annotations

import zlib
from dataclasses import asdict, dataclass, replace

import numpy as np

from g1fall.sim.robot import BREAKABLE, PUSH_BODIES, PUSH_PROFILES, PhysicsShift

SCENARIOS = ("stance-push", "walk-push", "walk-break")

PAPER_FORCES = (350.0, 550.0, 750.0)
PAPER_DIRECTIONS = tuple(float(d) for d in range(0, 360, 45))  # degrees: 0, π/4, …, 7π/4
PAPER_SPEEDS = (0.15, 0.4, 0.75)
PAPER_BROKEN = tuple(f"left_{j}" for j in ("ankle_roll", "ankle_pitch", "knee", "hip_roll", "hip_pitch", "hip_yaw"))
PAPER_ROLLOUTS = {"stance-push": 98, "walk-push": 98, "walk-break": 112}

# Not given by the paper (README, "Push model"): a 0.1 s half-sine pulse peaking at the paper's force,
# chosen by the measured criterion there (DPC falls, nothing that holds a posture somersaults). A constant
# 0.2 s push stays available as push_duration=0.2, push_profile="constant".
DEFAULT_PUSH_DURATION = 0.1
DEFAULT_PUSH_PROFILE = "half-sine"
LEGACY_PUSH_DURATION = 0.2  # the seeds of walk-break configs (no push) keep the key of this duration
WINDOW = 3.0  # s recorded from the event (the default; a config may record longer: Config.window)
MAX_WINDOW = 20.0  # s
PRE_EVENT = {"stance-push": 1.0, "walk-push": 2.5, "walk-break": 2.5}  # s before the earliest event
EVENT_JITTER = 0.5  # s: the event tick is uniform in [pre, pre + jitter]
JOINT_NOISE = 0.05  # rad: initial joint positions default ± U(−0.05, 0.05)

# FastSAC walker: forward command -> achieved forward speed (m/s), 8 s runs, mean over the last 6 s
# (benchmarks/calibrate_walker.py). The command range is [-1, 1]: 0.75 m/s is out of reach (0.73).
WALKER = "fastsac"
SPEED_CALIBRATION = (
    (0.0, 0.0), (0.15, 0.105), (0.2, 0.147), (0.22, 0.165), (0.25, 0.19), (0.45, 0.37),
    (0.5, 0.415), (0.55, 0.453), (0.6, 0.491), (0.9, 0.688), (1.0, 0.731),
)


def command_for_speed(speed: float) -> float:
    """Walker command that reaches ``speed`` (linear interpolation of the calibration; capped at 1)."""
    cmds, speeds = zip(*SPEED_CALIBRATION)
    return float(np.interp(speed, speeds, cmds, right=1.0))


@dataclass(frozen=True)
class Config:
    """One benchmark configuration: a push (force, direction, body) or a broken actuator, at a speed."""

    scenario: str
    force: float = 0.0  # N
    direction: float = 0.0  # degrees, world frame, 0 = +x (the robot's initial forward)
    body: str = "torso"
    speed: float = 0.0  # m/s target walking speed (0 = standing)
    broken: str = ""  # actuator name, e.g. "left_knee"
    push_duration: float = DEFAULT_PUSH_DURATION
    push_profile: str = DEFAULT_PUSH_PROFILE
    shift: PhysicsShift = PhysicsShift()  # robustness benchmark: the robot differs from the nominal model
    # s recorded from the event. Not part of the seed: a longer window records the same rollouts for longer (a
    # slow topple that the 3 s window counts as a stand can show as a fall), so its first 3 s are the default's.
    window: float = WINDOW

    @property
    def is_push(self) -> bool:
        return self.scenario != "walk-break"

    @property
    def id(self) -> str:
        """E.g. ``550N_90deg_head``, ``right_knee_0.4mps``; ``…@friction0.4`` on a shifted robot."""
        return self.base_id + (f"@{self.shift.label}" if not self.shift.nominal else "")

    @property
    def group(self) -> str:
        """Where summaries pool this config: its scenario, or ``scenario@shift`` on a shifted robot."""
        return self.scenario + (f"@{self.shift.label}" if not self.shift.nominal else "")

    @property
    def base_id(self) -> str:
        if self.is_push:
            name = f"{self.force:g}N_{self.direction:g}deg_{self.body}"
        else:
            name = f"{self.broken}"
        if self.scenario != "stance-push":
            name += f"_{self.speed:g}mps"
        return name

    @property
    def command(self) -> float:
        return command_for_speed(self.speed) if self.speed > 0 else 0.0

    def seed(self, base_seed: int, rollout: int) -> np.random.SeedSequence:
        """Seeds depend on the config's identity, never on the order or the worker that runs it."""
        # walk-break has no push: its seeds do not depend on the push model; a constant push keeps the
        # key it had before push profiles existed
        duration = self.push_duration if self.is_push else LEGACY_PUSH_DURATION
        profile = "" if not self.is_push or self.push_profile == "constant" else f"/{self.push_profile}"
        # base_id: a shifted robot meets the same noise, event time and push as the nominal one (paired)
        key = zlib.crc32(f"{self.scenario}/{self.base_id}/{duration:g}{profile}".encode())
        return np.random.SeedSequence([base_seed, key, rollout])

    def factors(self) -> dict:
        d = asdict(self)
        shift = d.pop("shift")
        d["shift"] = self.shift.label
        d.update(shift)
        d["config"] = self.id
        return d


@dataclass(frozen=True)
class Grid:
    """Factor levels of one scenario; defaults are the paper's."""

    forces: tuple[float, ...] | None = None
    directions: tuple[float, ...] | None = None
    bodies: tuple[str, ...] | None = None
    speeds: tuple[float, ...] | None = None
    broken: tuple[str, ...] | None = None
    push_duration: float = DEFAULT_PUSH_DURATION
    push_profile: str = DEFAULT_PUSH_PROFILE
    shifts: tuple[PhysicsShift, ...] = (PhysicsShift(),)  # one more factor: the robot's physics
    window: float = WINDOW  # s recorded from the event


# the robustness preset (`g1fall evaluate --robustness`): one shift at a time, beside the nominal robot
ROBUSTNESS_SHIFTS = (
    PhysicsShift(), PhysicsShift(friction=0.4), PhysicsShift(friction=1.2),
    PhysicsShift(torso_mass_offset=-1.0), PhysicsShift(torso_mass_offset=3.0),
    PhysicsShift(gain_scale=0.8), PhysicsShift(gain_scale=1.2),
    PhysicsShift(latency_ms=10.0), PhysicsShift(latency_ms=20.0), PhysicsShift(latency_ms=40.0),
    PhysicsShift(motor_strength=0.7),
)
# its grid: a subset of the paper's, so that 11 robots x 5 algorithms fit in minutes
ROBUSTNESS_GRID = {
    "stance-push": dict(forces=(550.0, 750.0), bodies=("torso",)),
    "walk-push": dict(bodies=("torso",), speeds=(0.4,)),
    "walk-break": dict(speeds=(0.4,)),
}


def shift_product(friction=None, torso_mass_offset=None, gain_scale=None, latency_ms=None,
                  motor_strength=None) -> tuple[PhysicsShift, ...]:
    """Every combination of the given levels (``None``: nominal only); ValueError names a bad value."""
    levels = {"friction": friction or (PhysicsShift.friction,), "torso_mass_offset": torso_mass_offset or (0.0,),
              "gain_scale": gain_scale or (1.0,), "latency_ms": latency_ms or (0.0,),
              "motor_strength": motor_strength or (1.0,)}
    out = [PhysicsShift()]
    for name, values in levels.items():
        out = [replace(s, **{name: float(v)}) for s in out for v in values]
    return tuple(dict.fromkeys(out))


MAX_FORCE = 5000.0  # N: about seven times the paper's strongest push; beyond it nothing is a fall-protection test


def validate_grid(grid: Grid) -> None:
    """Raise ValueError (one line, naming the bad value and the accepted ones) for a bad override."""
    for what, values in (("forces", grid.forces), ("directions", grid.directions), ("bodies", grid.bodies),
                         ("speeds", grid.speeds), ("broken", grid.broken)):
        seen = set()
        for v in values or ():
            if v in seen:  # a config counted twice would weigh twice in every mean
                shown = f"{v:g}" if isinstance(v, float) else v
                raise ValueError(f"bad --{what} '{shown}': given twice; accepted: each value once")
            seen.add(v)
    for b in grid.bodies or ():
        if b not in PUSH_BODIES:
            raise ValueError(f"unknown body '{b}'; accepted: {', '.join(PUSH_BODIES)}")
    for j in grid.broken or ():
        if j not in BREAKABLE:
            raise ValueError(f"unknown actuator '{j}'; accepted: {', '.join(BREAKABLE)}")
    for f in grid.forces or ():
        if not 0 <= f <= MAX_FORCE:  # NaN included
            raise ValueError(f"bad force {f:g} N; accepted: 0 <= force <= {MAX_FORCE:g} (0 = unperturbed run)")
    for d in grid.directions or ():
        if not -360 <= d <= 360:  # NaN included
            raise ValueError(f"bad direction {d:g} deg; accepted: -360 <= direction <= 360 (0 = +x, the robot's front)")
    for s in grid.speeds or ():
        if not 0 < s <= 1.0:
            raise ValueError(f"bad speed {s:g} m/s; accepted: 0 < speed <= 1.0 (the walker reaches at most 0.73)")
    if not 0 < grid.push_duration <= 2.0:
        raise ValueError(f"bad push duration {grid.push_duration:g} s; accepted: 0 < duration <= 2")
    if grid.push_profile not in PUSH_PROFILES:
        raise ValueError(f"unknown push profile '{grid.push_profile}'; accepted: {', '.join(PUSH_PROFILES)}")
    if not 1.0 <= grid.window <= MAX_WINDOW:  # NaN included
        raise ValueError(f"bad window {grid.window:g} s; accepted: 1 <= window <= {MAX_WINDOW:g} (default {WINDOW:g})")


def configs(scenario: str, grid: Grid = Grid()) -> list[Config]:
    """All configurations of ``scenario`` (the paper's grid unless ``grid`` overrides factors)."""
    if scenario not in SCENARIOS:
        raise ValueError(f"unknown scenario '{scenario}'; accepted: {', '.join(SCENARIOS)}, all")
    validate_grid(grid)
    dirs = grid.directions or PAPER_DIRECTIONS
    bodies = grid.bodies or PUSH_BODIES
    speeds = grid.speeds or PAPER_SPEEDS
    base = Config(scenario, push_duration=grid.push_duration, push_profile=grid.push_profile, window=grid.window)
    if scenario == "stance-push":
        forces = grid.forces or PAPER_FORCES
        nominal = [replace(base, force=f, direction=d, body=b) for f in forces for d in dirs for b in bodies]
    elif scenario == "walk-push":
        forces = grid.forces or (750.0,)
        nominal = [replace(base, force=f, direction=d, body=b, speed=s)
                   for s in speeds for f in forces for d in dirs for b in bodies]
    else:
        broken = grid.broken or PAPER_BROKEN
        nominal = [replace(base, broken=j, speed=s) for s in speeds for j in broken]
    return [replace(c, shift=sh) for sh in grid.shifts for c in nominal]


def find_config(scenario: str, key: str) -> Config:
    """A config of the paper's grid of ``scenario`` by index ("0") or id ("550N_90deg_head")."""
    if scenario not in SCENARIOS:
        raise ValueError(f"unknown scenario '{scenario}'; accepted: {', '.join(SCENARIOS)}")
    grid = configs(scenario)
    ids = [c.id for c in grid]
    if key.isdigit() and int(key) < len(grid):
        return grid[int(key)]
    if key in ids:
        return grid[ids.index(key)]
    raise ValueError(f"unknown config '{key}' of {scenario}; accepted: 0..{len(grid) - 1} or an id such as {ids[0]}")


def expand(scenario: str) -> tuple[str, ...]:
    if scenario == "all":
        return SCENARIOS
    if scenario not in SCENARIOS:
        raise ValueError(f"unknown scenario '{scenario}'; accepted: {', '.join(SCENARIOS)}, all")
    return (scenario,)
