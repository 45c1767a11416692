"""The G1 falling world: one MuJoCo model, one PD law, pushes and broken actuators.

Everything that steps MuJoCo lives here, so the benchmark and the training env see the same physics.

Model edits against Menagerie's ``unitree_g1/scene.xml`` (all documented in the README, "The world"):
- Menagerie's fixed-gain position servos -> our PD law τ = clip(Kp·(a − q) − Kd·q̇, ±effort) with
  gains set at run time by whoever is in control (walker, DPC, policy) and zero gains for a broken
  actuator. MuJoCo evaluates it as an affine actuator (gain Kp, bias −Kp·q − Kd·q̇, force range = the
  effort limit) so that ``implicitfast`` integrates the damping implicitly: the same law computed
  explicitly in Python at 200 Hz is unstable with the stiff fall-protection gains (DPC fell in 5 of 6
  unpushed runs with 0.02 rad of initial joint noise; implicit: none);
- physics at 200 Hz (dt 0.005), as the walker was trained and as the paper's PD runs;
- a floor with an explicit friction, solref and a geom priority above the feet (otherwise the
  feet's priority-1 friction of 0.6 wins for every foot contact);
- self-collision on, minus pairs of bodies of the same limb whose convex-hull meshes overlap in
  poses the real links never collide in (see :data:`EXCLUDED_PAIRS`);
- sensors off (``mjDSBL_SENSOR``): nothing reads the model's two IMUs (observations come from the state),
  and their accelerometers made every ``mj_step`` run ``mj_rnePostConstraint``; the trajectory is bit-identical.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field

import mujoco
import numpy as np

from g1fall.sim.assets import g1_scene_xml

DT = 0.005
DECIMATION = 4  # policy / controller at 50 Hz over the 200 Hz PD
PD_HZ = 200  # = 1 / DT
CONTROL_HZ = 50  # = PD_HZ / DECIMATION
CONTROL_DT = DT * DECIMATION  # one control tick, 0.02 s
SOFT_LIMIT = 0.95  # fraction of a joint's range / effort limit beyond which it counts as at its limit

JOINT_NAMES: tuple[str, ...] = (
    "left_hip_pitch", "left_hip_roll", "left_hip_yaw", "left_knee", "left_ankle_pitch", "left_ankle_roll",
    "right_hip_pitch", "right_hip_roll", "right_hip_yaw", "right_knee", "right_ankle_pitch", "right_ankle_roll",
    "waist_yaw", "waist_roll", "waist_pitch",
    "left_shoulder_pitch", "left_shoulder_roll", "left_shoulder_yaw", "left_elbow",
    "left_wrist_roll", "left_wrist_pitch", "left_wrist_yaw",
    "right_shoulder_pitch", "right_shoulder_roll", "right_shoulder_yaw", "right_elbow",
    "right_wrist_roll", "right_wrist_pitch", "right_wrist_yaw",
)
NJ = len(JOINT_NAMES)

# The walker's default pose (holosoma G1 29-DoF), also DPC's target and our policy's action origin.
DEFAULT_POSE = np.array(
    [-0.312, 0.0, 0.0, 0.669, -0.363, 0.0] * 2
    + [0.0, 0.0, 0.0]
    + [0.2, 0.2, 0.0, 0.6, 0.0, 0.0, 0.0]
    + [0.2, -0.2, 0.0, 0.6, 0.0, 0.0, 0.0]
)

# Gains of the fall-protection PD (DPC and our policy). The walker's gains (ankle Kp 28.5 N·m/rad)
# cannot hold a standing pose (m·g·h ≈ 200 N·m/rad): DPC with them topples at ≈1.4 s unpushed.
# These are the walker's gains ×FALL_PD_SCALE, Kd ×sqrt(FALL_PD_SCALE) (same damping ratio);
# ×8 is the smallest scale that stood in all of 6 unpushed 4 s runs with 0.05 rad joint noise; ×10 leaves
# margin (README, "The world").
FALL_PD_SCALE = 10.0

# Pairs of bodies of one limb that Menagerie's convex hulls make collide although the real links
# don't: the hulls of hip pitch, knee and ankle links overlap deep (up to 65 mm, tens of kN) when the
# leg folds. Parent-child pairs are excluded by MuJoCo already.
_LEG = ("hip_pitch_link", "hip_roll_link", "hip_yaw_link", "knee_link", "ankle_pitch_link", "ankle_roll_link")
_ARM = ("shoulder_pitch_link", "shoulder_roll_link", "shoulder_yaw_link", "elbow_link",
        "wrist_roll_link", "wrist_pitch_link", "wrist_yaw_link")
EXCLUDED_PAIRS: tuple[tuple[str, str], ...] = tuple(
    (f"{side}_{a}", f"{side}_{b}")
    for side in ("left", "right")
    for chain in (_LEG, _ARM)
    for i, a in enumerate(chain)
    for b in chain[i + 2 :]
) + tuple(("pelvis", f"{side}_{b}") for side in ("left", "right") for b in _LEG[1:3])

PUSH_BODIES = ("head", "torso", "pelvis")
# how a push's force runs over its duration: "constant" (a step of ``force`` N), "half-sine" (a pulse
# force·sin(π·t/duration) peaking at ``force`` N, impulse 2/π·force·duration)
PUSH_PROFILES = ("constant", "half-sine")
# Joints the paper breaks (either leg); names as accepted on the command line, e.g. "left_knee".
BREAKABLE = tuple(f"{side}_{j}" for side in ("left", "right")
                  for j in ("hip_pitch", "hip_roll", "hip_yaw", "knee", "ankle_pitch", "ankle_roll"))
CRITICAL_BODIES = ("pelvis", "torso_link")  # the head is a geom of torso_link


@dataclass(frozen=True)
class FloorConfig:
    """Contact parameters of the floor; peak forces depend on them (README, "The world")."""

    friction: float = 0.8
    solref: tuple[float, float] = (0.02, 1.0)  # MuJoCo's default; stiffer is clamped to 2·dt anyway
    solimp: tuple[float, ...] = (0.9, 0.95, 0.001, 0.5, 2.0)
    priority: int = 2  # above the feet's priority 1, so the floor's friction is used


@dataclass(frozen=True)
class WorldConfig:
    dt: float = DT
    floor: FloorConfig = field(default_factory=FloorConfig)
    self_collision: bool = True
    exclude_artefact_pairs: bool = True


@dataclass(frozen=True)
class PhysicsShift:
    """A robot that differs from the nominal model, for the robustness benchmark (``g1fall evaluate --robustness``).

    Applied to every controller alike: floor friction, mass added to the torso link (its inertia scaled
    with it), every PD gain (Kp ×S, Kd ×√S: the same damping ratio), a command latency (each new PD target
    and gain applied ``latency_ms`` later, rounded to whole physics steps) and the motor strength (effort
    limits ×S). The defaults are the nominal model: a nominal shift changes no number.
    """

    friction: float = FloorConfig.friction
    torso_mass_offset: float = 0.0  # kg
    gain_scale: float = 1.0
    latency_ms: float = 0.0
    motor_strength: float = 1.0

    LIMITS = {"friction": (0.0, 5.0), "torso_mass_offset": (-5.0, 30.0), "gain_scale": (0.0, 5.0),
              "latency_ms": (0.0, 200.0), "motor_strength": (0.0, 5.0)}  # friction, gains, strength: > low

    def __post_init__(self) -> None:
        for name, (lo, hi) in self.LIMITS.items():
            v = getattr(self, name)
            closed = name in ("torso_mass_offset", "latency_ms")  # these may sit on the low end
            ok = isinstance(v, (int, float)) and math.isfinite(v) and (lo <= v if closed else lo < v) and v <= hi
            if not ok:
                low = f"{lo:g} <=" if closed else f"{lo:g} <"
                raise ValueError(f"bad {name.replace('_', '-')} {v!r}; accepted: {low} value <= {hi:g}")

    @property
    def nominal(self) -> bool:
        return self == PhysicsShift()

    @property
    def label(self) -> str:
        """``""`` at nominal, else the shifted factors, e.g. ``friction0.4`` or ``latency20ms+strength0.7``."""
        parts = []
        if self.friction != FloorConfig.friction:
            parts.append(f"friction{self.friction:g}")
        if self.torso_mass_offset:
            parts.append(f"torso{self.torso_mass_offset:+g}kg")
        if self.gain_scale != 1.0:
            parts.append(f"gains{self.gain_scale:g}")
        if self.latency_ms:
            parts.append(f"latency{self.latency_ms:g}ms")
        if self.motor_strength != 1.0:
            parts.append(f"strength{self.motor_strength:g}")
        return "+".join(parts)


def build_model(cfg: WorldConfig = WorldConfig()) -> mujoco.MjModel:
    """Compile Menagerie's G1 scene with the edits listed in the module docstring."""
    spec = mujoco.MjSpec.from_file(str(g1_scene_xml()))
    spec.option.timestep = cfg.dt
    spec.option.disableflags |= mujoco.mjtDisableBit.mjDSBL_SENSOR  # unread IMUs (module docstring)
    for act in spec.actuators:
        joint = spec.joint(act.target)
        limit = float(joint.actfrcrange[1])
        act.set_to_position(kp=1.0, kv=0.0)  # affine PD; gains are overwritten by World.set_gains
        act.inheritrange = 0.0
        act.ctrllimited = mujoco.mjtLimited.mjLIMITED_FALSE  # ctrl is the PD target (rad)
        act.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
        act.forcerange = [-limit, limit]
    floor = spec.geom("floor")
    floor.priority = cfg.floor.priority
    floor.friction = [cfg.floor.friction, 0.005, 0.0001]
    floor.solref = list(cfg.floor.solref)
    floor.solimp = list(cfg.floor.solimp)
    if not cfg.self_collision:
        # robot geoms collide with the floor only: contype 1 / conaffinity 0 on the robot, floor 1 / 1
        for g in spec.geoms:
            if g.name != "floor" and g.contype:
                g.conaffinity = 0
                g.contype = 1
    elif cfg.exclude_artefact_pairs:
        for a, b in EXCLUDED_PAIRS:
            spec.add_exclude(bodyname1=a, bodyname2=b)
    return spec.compile()


class World:
    """One G1 in MuJoCo with a 200 Hz PD law, pushes and broken actuators.

    ``step(target, kp, kd)`` advances one physics step (dt) with
    ``τ = clip(kp·(target − q) − kd·q̇, ±effort)``; a broken joint gets τ = 0.
    The applied torques are in ``data.actuator_force`` after the step.
    """

    def __init__(self, cfg: WorldConfig = WorldConfig()):
        self.cfg = cfg
        self.model = build_model(cfg)
        self.data = mujoco.MjData(self.model)
        m, d = self.model, self.data
        self.dt = m.opt.timestep
        self.control_dt = DECIMATION * self.dt  # one 50 Hz control tick
        jids = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, n + "_joint") for n in JOINT_NAMES]
        assert jids == list(range(1, NJ + 1)), "unexpected joint order in the G1 model"
        self.body_names = tuple(m.body(i).name for i in range(1, m.nbody))
        self.body_mass = m.body_mass[1:].copy()
        self.total_mass = float(self.body_mass.sum())
        self.joint_range = m.jnt_range[1:].copy()
        self.effort_limit = m.actuator_forcerange[:, 1].copy()
        self.floor_geom = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "floor")
        self.pelvis_id = self.body_id("pelvis")
        self.torso_id = self.body_id("torso_link")
        # pelvis and torso (with the head) as indices into per-body arrays without the world body
        self.critical_ids = np.array([self.pelvis_id - 1, self.torso_id - 1])
        self.wrist_ids = np.array([self.body_id(f"{side}_wrist_{part}_link") for side in ("left", "right")
                                   for part in ("roll", "pitch", "yaw")])
        head_mesh = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_MESH, "head_link")
        self.head_geom = int(np.flatnonzero((m.geom_dataid == head_mesh) & (m.geom_contype > 0))[0])
        # cached views into MjData (the buffers never move)
        self.q = d.qpos[7:]
        self.qd = d.qvel[6:]
        self._ctrl = d.ctrl  # written every physics step: an MjData attribute read costs ~1 µs
        self.torso_xmat = d.xmat[self.torso_id].reshape(3, 3)  # torso_link's orientation (its IMU), world frame
        self.torso_angvel = d.cvel[self.torso_id, :3]  # and its world-frame angular velocity
        self.alive = np.ones(NJ)
        self._gains: tuple = (None, None)  # (kp, kd) last written into the model; None: rewrite
        self._push_body = -1
        self._push_force = np.zeros(3)
        self._push_end = -1.0
        self._push_at_head = False
        self._push_peak = np.zeros(3)
        self._push_start = 0.0
        self._push_duration = 0.0
        self._push_shaped = False  # the force changes over the push (half-sine): rescale it every step
        self.stand_height = self._stand_height()
        # nominal physics, restored exactly by apply_shift(PhysicsShift())
        self._nominal = (m.geom_friction[self.floor_geom, 0], m.body_mass[self.torso_id],
                         m.body_inertia[self.torso_id].copy(), m.actuator_forcerange.copy())
        self.shift = PhysicsShift()
        self._kp_scale, self._kd_scale = 1.0, 1.0
        self._latency = 0  # physics steps
        self._queue: deque = deque()  # commands issued but not yet applied (latency)
        self._queue_saved: list = []
        # live views of MuJoCo's divergence counters (the structs never move), read every step by unstable()
        self._bad_warnings = tuple(d.warning[int(k)] for k in (
            mujoco.mjtWarning.mjWARN_BADQPOS, mujoco.mjtWarning.mjWARN_BADQVEL, mujoco.mjtWarning.mjWARN_BADQACC))

    # ------------------------------------------------------------------ set-up
    def body_id(self, name: str) -> int:
        return mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, name)

    def _stand_height(self) -> float:
        """Pelvis height at which the default pose's lowest foot sphere just touches the floor."""
        m, d = self.model, self.data
        d.qpos[:] = 0
        d.qpos[3] = 1.0
        d.qpos[2] = 1.0
        d.qpos[7:] = DEFAULT_POSE
        mujoco.mj_kinematics(m, d)
        foot = m.geom_bodyid == self.body_id("left_ankle_roll_link")
        foot |= m.geom_bodyid == self.body_id("right_ankle_roll_link")
        foot &= m.geom_type == mujoco.mjtGeom.mjGEOM_SPHERE
        lowest = np.min(d.geom_xpos[foot, 2] - m.geom_size[foot, 0])
        return 1.0 - float(lowest)

    def reset(
        self,
        joint_pos: np.ndarray | None = None,
        joint_vel: np.ndarray | None = None,
        base_lin_vel: np.ndarray | None = None,
        yaw: float = 0.0,
    ) -> None:
        """Stand the robot on the floor at ``joint_pos`` (default pose) with the pelvis level."""
        m, d = self.model, self.data
        mujoco.mj_resetData(m, d)
        d.qpos[2] = self.stand_height
        d.qpos[3:7] = (np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2))
        self.q[:] = DEFAULT_POSE if joint_pos is None else joint_pos
        if joint_vel is not None:
            self.qd[:] = joint_vel
        if base_lin_vel is not None:
            d.qvel[0:3] = base_lin_vel
        self.repair()
        self.clear_push()
        self._queue.clear()
        mujoco.mj_forward(m, d)

    # ------------------------------------------------------------------ events
    def push(self, body: str, force: float, direction: float, duration: float, profile: str = "constant") -> None:
        """Start a horizontal push of ``force`` N at world heading ``direction`` (rad) for ``duration`` s.

        ``torso``/``pelvis`` are pushed at their centre of mass; ``head`` at the head geom's position on
        torso_link (force plus the moment about torso_link's centre of mass, updated every step).
        ``profile``: ``constant`` (``force`` throughout) or ``half-sine`` (``force``·sin(π·t/duration),
        evaluated at the middle of each physics step; ``force`` is the peak).
        """
        if body not in PUSH_BODIES:
            raise ValueError(f"unknown push body '{body}'; accepted: {', '.join(PUSH_BODIES)}")
        if profile not in PUSH_PROFILES:
            raise ValueError(f"unknown push profile '{profile}'; accepted: {', '.join(PUSH_PROFILES)}")
        self._push_body = self.pelvis_id if body == "pelvis" else self.torso_id
        self._push_at_head = body == "head"
        self._push_peak[:] = (force * np.cos(direction), force * np.sin(direction), 0.0)
        self._push_force[:] = self._push_peak
        self._push_start = self.data.time
        self._push_duration = duration
        self._push_shaped = profile == "half-sine"
        self._push_end = self.data.time + duration - 1e-9
        self._apply_push()

    def clear_push(self) -> None:
        self.data.xfrc_applied[:] = 0.0
        self._push_body = -1
        self._push_end = -1.0

    @property
    def pushing(self) -> bool:
        return self._push_body >= 0

    def break_actuator(self, joint: str) -> None:
        """From now on ``joint`` (e.g. ``left_knee``) outputs zero torque."""
        if joint not in JOINT_NAMES:
            raise ValueError(f"unknown actuator '{joint}'; accepted: {', '.join(JOINT_NAMES)}")
        i = JOINT_NAMES.index(joint)
        self.alive[i] = 0.0
        self.model.actuator_biasprm[i, 0] = 0.0  # its feedforward torque too (set_feedforward)
        self._gains = (None, None)

    def apply_shift(self, shift: PhysicsShift) -> None:
        """Make this robot the shifted one (``PhysicsShift()``: the nominal model, exactly)."""
        m = self.model
        friction, mass, inertia, forcerange = self._nominal
        m.geom_friction[self.floor_geom, 0] = shift.friction if shift.friction != FloorConfig.friction else friction
        m.body_mass[self.torso_id] = mass + shift.torso_mass_offset
        m.body_inertia[self.torso_id] = inertia * (1.0 + shift.torso_mass_offset / mass)
        m.actuator_forcerange[:] = forcerange * shift.motor_strength
        self.effort_limit = m.actuator_forcerange[:, 1].copy()
        self.body_mass = m.body_mass[1:].copy()
        self.total_mass = float(self.body_mass.sum())
        self._kp_scale, self._kd_scale = shift.gain_scale, math.sqrt(shift.gain_scale)
        self.set_latency(int(round(shift.latency_ms / 1000.0 / self.dt)))
        self._queue_saved = []
        self._gains = (None, None)
        self.shift = shift

    def set_latency(self, steps: int, in_flight: tuple | None = None) -> None:
        """From now on each command of :meth:`step` reaches the PD ``steps`` physics steps after it is issued (the
        one command latency of the project: a physics shift's ``latency_ms`` and the training env's per-episode
        draw both set it). ``in_flight`` (target, kp, kd): the command the PD holds until the first one arrives, as
        if issued for the last ``steps`` steps; None: the first command issued acts at once and holds until then."""
        self._latency = int(steps)
        self._queue.clear()
        if in_flight is not None and self._latency:
            target, kp, kd = in_flight
            self._queue.extend((np.array(target, dtype=np.float64), kp, kd) for _ in range(self._latency))

    def repair(self) -> None:
        """Every actuator works again (and no feedforward torque is applied)."""
        self.alive[:] = 1.0
        self.model.actuator_biasprm[:, 0] = 0.0
        self._gains = (None, None)

    def set_gains(self, kp: np.ndarray | float, kd: np.ndarray | float) -> None:
        """Write the PD gains (zero for broken joints) into the model's affine actuators."""
        m = self.model
        kp_eff = np.broadcast_to(kp, (NJ,)) * self.alive * self._kp_scale  # x1.0 at nominal: the same numbers
        kd_eff = np.broadcast_to(kd, (NJ,)) * self.alive * self._kd_scale
        m.actuator_gainprm[:, 0] = kp_eff
        m.actuator_biasprm[:, 1] = -kp_eff
        m.actuator_biasprm[:, 2] = -kd_eff
        self._gains = (kp, kd)

    def set_feedforward(self, tau: np.ndarray | float) -> None:
        """Add ``tau`` (N·m per joint, zero on a broken joint) to the PD law from now on, inside the effort limit:
        the τ_ff + Kd·q̇* terms of a Unitree motor command, which the sim bridge applies as the robot's motor
        controller does (``g1fall sim-bridge``). Zero unless set; :meth:`repair` zeroes it."""
        self.model.actuator_biasprm[:, 0] = np.broadcast_to(tau, (NJ,)) * self.alive

    def _apply_push(self) -> None:
        d, b, f = self.data, self._push_body, self._push_force
        if self._push_shaped:  # half-sine at the middle of the coming step
            phase = (d.time - self._push_start + 0.5 * self.dt) / self._push_duration
            np.multiply(self._push_peak, np.sin(np.pi * min(phase, 1.0)), out=f)
        d.xfrc_applied[b, :3] = f
        if self._push_at_head:
            r = d.geom_xpos[self.head_geom] - d.xipos[b]
            d.xfrc_applied[b, 3:] = (r[1] * f[2] - r[2] * f[1], r[2] * f[0] - r[0] * f[2], r[0] * f[1] - r[1] * f[0])

    # ------------------------------------------------------------------ stepping
    def step(self, target: np.ndarray, kp: np.ndarray | float, kd: np.ndarray | float) -> None:
        """One physics step under the PD law (torque clipped at the effort limit)."""
        d = self.data
        if self._latency:  # the command issued now is applied `_latency` steps later; until then the older ones
            self._queue.append((np.array(target, dtype=np.float64), kp, kd))
            target, kp, kd = self._queue.popleft() if len(self._queue) > self._latency else self._queue[0]
        g = self._gains
        if kp is not g[0] or kd is not g[1]:  # controllers hand back the same arrays: cheap check
            self.set_gains(kp, kd)
        self._ctrl[:] = target
        if self._push_body >= 0:
            if d.time >= self._push_end:
                self.clear_push()
            elif self._push_at_head or self._push_shaped:
                self._apply_push()
        mujoco.mj_step(self.model, d)

    # ------------------------------------------------------------------ read-outs
    def projected_gravity(self) -> np.ndarray:
        """Gravity direction in the pelvis frame, Rᵀ·[0, 0, −1]."""
        w, x, y, z = self.data.qpos[3:7].tolist()  # Python floats: the same products, cheaper than numpy scalars
        return -np.array([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)])

    def roll_pitch(self) -> tuple[float, float]:
        """Pelvis roll and pitch (rad) from its quaternion (scalar math: called every policy step)."""
        w, x, y, z = self.data.qpos[3:7].tolist()
        # numpy's arctan2/arcsin, not math's: they differ in the last bit, and results must not change
        roll = float(np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y)))
        pitch = float(np.arcsin(min(1.0, max(-1.0, 2 * (w * y - z * x)))))
        return roll, pitch

    def unstable(self) -> bool:
        """True when MuJoCo flagged a divergence (it then resets the state itself) or the state is not finite."""
        q, qd, qa = self._bad_warnings
        return bool(q.number or qd.number or qa.number) or not math.isfinite(self.data.qpos.sum())

    def get_state(self) -> np.ndarray:
        spec = mujoco.mjtState.mjSTATE_INTEGRATION
        state = np.empty(mujoco.mj_stateSize(self.model, spec))
        mujoco.mj_getState(self.model, self.data, state, spec)
        self._queue_saved = list(self._queue)  # commands in flight belong to the state (latency)
        return state

    def set_state(self, state: np.ndarray) -> None:
        mujoco.mj_setState(self.model, self.data, state, mujoco.mjtState.mjSTATE_INTEGRATION)
        mujoco.mj_forward(self.model, self.data)
        self._queue = deque(self._queue_saved)
