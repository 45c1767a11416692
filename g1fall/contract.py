"""The observation/action contract: what a robot-side runtime must reproduce to run a g1fall policy.

A fall policy runs at 50 Hz (:data:`g1fall.sim.robot.CONTROL_DT`). Each tick it reads the last :data:`HISTORY`
actor observations (:func:`actor_obs`, oldest first) and returns an action a ∈ [−1, 1]²⁹, which
:class:`Actuation` turns into a PD target with its gains (:meth:`Actuation.command`; tick by tick with its state,
:class:`ActionMapper`); the 200 Hz PD law of :class:`g1fall.sim.robot.World` holds that command for four physics
steps.

"The stiff hold" is DPC's command: :data:`HOLD_TARGET` (the default pose) with the fall-protection gains. Three
mechanisms lead into it, each named for what it does:
- the fault gate (:class:`FaultGate`, shipped: metadata ``hold_gate``, ``hyperparams/hold_gate.yml``): the events it
  routes to the hold (an actuator fault at a slow walk) meet the stiff hold first, until the gate's release rule
  fires, then the network;
- ``g1fall evaluate --trigger hold`` (the benchmark's): the stiff hold from the event until the release rule of
  ``hyperparams/release.yml`` fires, then the algorithm under test;
- the hold action (an option, off in every shipped recipe: ``leg_gain_max`` > 0): a 30th entry s of the action; the
  policy starts held and the first tick with s ≤ 0 releases it into the soft mapping for good
  (:class:`HoldActionLatch`; with ``hold_window`` s counts only in the takeover's first ticks, after which the
  release rule lets go).
A release rule is the fall detector's keys (:class:`g1fall.bench.detector.DetectorConfig`) with thresholds for a
robot under the stiff hold.

An exported policy is an ONNX file with one
input :data:`ONNX_INPUT` [batch, 10, 92] and one output [batch, 29] (or [batch, 30] with the hold action);
:func:`onnx_metadata` is what its metadata carries (README, "Robot-side interface"). A file may carry a second
network for actuator faults: a second output, :data:`FAULT_OUTPUT`, whose action the runtime applies instead from the
first tick at which one of the robot's actuators has failed (its motor drivers report it, as the gate's route needs).
A recurrent policy (an LSTM, ``algo: recurrent_ppo``) carries its state as explicit inputs and outputs
(:class:`RecurrentState`): besides the history it reads :data:`RECURRENT_INPUTS`, returns :data:`RECURRENT_OUTPUTS`
after the action, and the runtime feeds those back the next tick; zero at every takeover.

This floor sits on the simulated world (``g1fall.sim``) and below both the benchmark (``g1fall.bench``) and
the learning stack (``g1fall.learn``): training, evaluation and deployment read the same functions.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import asdict, dataclass, replace
from functools import cache
from pathlib import Path
from typing import Protocol

import numpy as np
import onnxruntime as ort

from g1fall.sim.assets import walker_onnx
from g1fall.sim.robot import BREAKABLE, CONTROL_HZ, DEFAULT_POSE, FALL_PD_SCALE, JOINT_NAMES, NJ, PD_HZ, World

Command = tuple[np.ndarray, np.ndarray | float, np.ndarray | float]  # (PD target, Kp, Kd) for the next 4 physics steps

HISTORY = 10  # actor observations the adaptation module reads (the last is the current one)
N_OBS = 3 + 2 + 3 * NJ  # 92: ω torso (3), pelvis roll and pitch, q − q0 (29), q̇ (29), a_{t−1} (29)
ONNX_INPUT = "history"
OBSERVATION = "ang_vel_torso(3), pelvis_roll, pelvis_pitch, q-default(29), qd(29), last_action(29)"
# the metadata layout's version (key g1fall_version); 2 added leg_gain_max (the hold action), 3 hold_window and the
# release rule (hold_release_rule), 4 the fault gate (hold_gate), 5 the gate's walker route (hold_gate's
# walker_faults), 6 the fault network (fault_output: a second output, the action once an actuator has failed), 7
# the recurrent state (recurrent_state: inputs and outputs the runtime carries from tick to tick). A file without a
# recurrent state is written as version 6, byte for byte what the code wrote before 7: an evaluation that
# identifies its policy by the file's sha256 resumes across the change
ONNX_VERSION = "6"
RECURRENT_VERSION = "7"
FAULT_OUTPUT = "action_fault"  # the fault network's output, in a file that carries one (metadata fault_output)
RECURRENT_INPUTS = ("lstm_h", "lstm_c")  # a recurrent policy's state, read each tick ...
RECURRENT_OUTPUTS = ("lstm_h_out", "lstm_c_out")  # ... and written: the next tick's inputs
MAX_RECURRENT_LAYERS, MAX_RECURRENT_HIDDEN = 16, 4096


def actor_obs(world: World, last_action: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """The paper's actor observation (proprioception only); the same function feeds training and deployment."""
    out = np.empty(N_OBS, dtype=np.float32) if out is None else out
    # cvel[:, :3] is the world-frame angular velocity; rotate into the torso frame (its IMU)
    out[0:3] = world.torso_xmat.T @ world.torso_angvel
    out[3:5] = world.roll_pitch()
    out[5 : 5 + NJ] = world.q - DEFAULT_POSE
    out[5 + NJ : 5 + 2 * NJ] = world.qd
    out[5 + 2 * NJ :] = last_action
    return out


def onnx_session(path: str | Path) -> ort.InferenceSession:
    """A single-threaded CPU onnxruntime session (the benchmark parallelises over processes)."""
    opts = ort.SessionOptions()
    opts.intra_op_num_threads = 1
    opts.inter_op_num_threads = 1
    opts.log_severity_level = 4  # onnxruntime's own log lines would break a one-line error
    return ort.InferenceSession(str(path), opts, providers=["CPUExecutionProvider"])


@cache
def walker_session(name: str = "fastsac") -> ort.InferenceSession:
    """One session per walker and process (sessions are not picklable): the Baseline runs it, and its metadata
    holds the PD gains. (Reading that metadata with the ``onnx`` package instead would cost ~1 s of import.)"""
    return onnx_session(walker_onnx(name))


@cache
def walker_gains(name: str = "fastsac") -> tuple[np.ndarray, np.ndarray]:
    """(Kp, Kd) per joint as the holosoma walker ships them in its ONNX metadata (read once per process)."""
    meta = walker_session(name).get_modelmeta().custom_metadata_map
    dof = [n.removesuffix("_joint") for n in json.loads(meta["dof_names"])]
    if tuple(dof) != JOINT_NAMES:
        raise RuntimeError(f"walker '{name}' joint order differs from the G1 model")
    kp, kd = np.array(json.loads(meta["kp"])), np.array(json.loads(meta["kd"]))
    kp.flags.writeable = kd.flags.writeable = False  # cached: shared by every caller
    return kp, kd


def fall_pd_gains(scale: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """The fall-protection PD: walker gains ×FALL_PD_SCALE, Kd ×√FALL_PD_SCALE (same damping ratio).

    ``scale`` softens them further for a learned policy (``env.pd_gain_scale``): Kp ×scale, Kd ×√scale.
    """
    kp, kd = walker_gains("fastsac")
    return kp * FALL_PD_SCALE * scale, kd * np.sqrt(FALL_PD_SCALE * scale)


# A crouch of depth 1 bends each leg by hip pitch −0.5, knee +1, ankle pitch −0.5 rad: the foot keeps its pitch
# relative to the pelvis. Depth 1.2 puts the ankle target (−0.96 rad) past its lower limit (−0.87 rad).
CROUCH_DIRECTION = np.array([-0.5 if n.endswith("hip_pitch") else 1.0 if n.endswith("knee") else
                             -0.5 if n.endswith("ankle_pitch") else 0.0 for n in JOINT_NAMES])
LEGS = np.isin(JOINT_NAMES, BREAKABLE)  # the 12 leg joints


@dataclass(frozen=True)
class Actuation:
    """How a learned policy's action becomes a PD command (the ``env:`` block of a run, the ONNX metadata).

    target = nominal + ``action_scale`` · a[:29] with nominal = default pose + ``crouch`` · CROUCH_DIRECTION;
    gains = fall-protection PD × ``pd_gain_scale`` (× ``leg_gain_scale`` on leg joints), Kd × √scale.
    A crouched nominal with soft legs makes the untrained policy a soft crouch, which falls with less
    motion energy than DPC's stiff default pose (README, "Training experiments").

    The hold action (an option, off in every shipped recipe and file; ``tests/test_hold_action.py``):
    ``leg_gain_max`` > 0 adds s = a[29], a latch (:class:`HoldActionLatch`): from the takeover the command is the
    stiff hold of the default pose, with the leg gains × ``leg_gain_max`` (:meth:`hold_gains`; DPC exactly at
    ``leg_gain_max`` = ``pd_gain_scale`` = 1), whatever a[:29]; the first tick with s ≤ 0 releases it, and from that
    tick on the soft mapping above runs. Soft legs cannot keep a robot up, DPC's hold keeps some up: the latch lets the
    policy hold where that works and choose when to fall softly where it does not. A release sticks, so one sampled
    s ≤ 0 in training tries a whole soft fall (a per-tick blend of the two commands never left the hold).

    ``hold_window`` > 0 (ticks) limits the policy's say to the first ``hold_window`` ticks after the takeover: a hold
    that outlasts them is released by the release rule (``hyperparams/release.yml``, the pelvis tilt rule of
    ``--trigger hold``), never by s. Sampled per tick over a whole episode, s releases almost every hold long before
    a survivable episode ends, so the policy never sees a hold stand; inside a short window the choice is one
    decision, explored both ways, and the rule lets go of the holds that fall. Trained so, policies held after every
    event, where the benchmark charges a held fall; the shipped file meets the hold through its :class:`FaultGate`
    instead, and carries no hold action.
    """

    action_scale: float = 1.0
    pd_gain_scale: float = 1.0
    leg_gain_scale: float = 1.0
    crouch: float = 0.0
    leg_gain_max: float = 0.0  # 0: no hold action (29 actions)
    hold_window: float = 0.0  # ticks in which s may release the hold; later only the release rule (0: s, always)

    def __post_init__(self) -> None:
        if self.leg_gain_max and not self.leg_gain_max >= self.leg_gain_scale:  # NaN included
            raise ValueError(f"bad leg_gain_max {self.leg_gain_max!r}; accepted: 0 (no hold action) or a "
                             f"number >= leg_gain_scale ({self.leg_gain_scale!r})")
        w = self.hold_window
        if not (w >= 0 and w == int(w)) or (w and not self.leg_gain_max):  # NaN included
            raise ValueError(f"bad hold_window {w!r}; accepted: a whole number of ticks >= 0, and 0 without the "
                             "hold action (leg_gain_max 0)")
        # the nominal pose, computed once: command() runs every tick of training and evaluation
        object.__setattr__(self, "_nominal", DEFAULT_POSE + self.crouch * CROUCH_DIRECTION)

    @classmethod
    def from_mapping(cls, values: Mapping) -> Actuation:
        """From a run's ``env:`` block or ONNX metadata (strings); missing keys keep their defaults."""
        return cls(**{k: float(values[k]) for k in asdict(cls()) if k in values})

    @property
    def has_hold(self) -> bool:
        """Whether the action has the hold entry a[29]."""
        return self.leg_gain_max > 0

    @property
    def n_actions(self) -> int:
        return NJ + int(self.has_hold)

    @property
    def releases_by_rule(self) -> bool:
        """Whether a hold that outlasts ``hold_window`` is released by the release rule (else s releases it)."""
        return self.has_hold and self.hold_window > 0

    def without_hold(self) -> Actuation:
        """The mapping released from the start: what the soft mapping alone commands (its a = 0 controller)."""
        return replace(self, leg_gain_max=0.0, hold_window=0.0)

    def nominal(self) -> np.ndarray:
        """The soft mapping's target at a = 0 (a new array)."""
        return self._nominal.copy()

    def _legs_scaled(self, leg_scale: float) -> tuple[np.ndarray, np.ndarray]:
        """The fall-protection PD × ``pd_gain_scale`` with the leg joints' Kp × ``leg_scale`` and Kd × √``leg_scale``."""
        kp, kd = fall_pd_gains(self.pd_gain_scale)
        leg = np.where(LEGS, leg_scale, 1.0)
        return kp * leg, kd * np.sqrt(leg)

    def gains(self) -> tuple[np.ndarray, np.ndarray]:
        """The soft mapping's gains (after the release; the only ones without a hold action)."""
        return self._legs_scaled(self.leg_gain_scale)

    def hold_gains(self) -> tuple[np.ndarray, np.ndarray]:
        """The hold's gains: the fall-protection PD × ``pd_gain_scale``, legs × ``leg_gain_max`` (Kd × √); without a
        hold action, :meth:`gains` (nothing is ever held)."""
        return self._legs_scaled(self.leg_gain_max if self.has_hold else self.leg_gain_scale)

    def command(self, action: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """The soft mapping's PD target of an action: nominal + ``action_scale`` · clip(a[:29], −1, 1) (clipped first,
        as every runtime must). The one place the formula is written: the training env and the benchmark's learned
        controller reach it through :class:`ActionMapper`; a robot-side runtime reproduces it from the metadata
        (``nominal_pose``, ``action_scale``). ``out``: the (29,) array to write it into (none is allocated then)."""
        out = np.empty(NJ) if out is None else out
        np.minimum(action[:NJ], 1.0, out=out)  # np.clip without its Python wrapper (the same values, NaN included)
        np.maximum(out, -1.0, out=out)
        out *= self.action_scale
        out += self._nominal
        return out

    def metadata(self) -> dict[str, str]:
        return {k: repr(v) for k, v in asdict(self).items()}


HOLD_TARGET = DEFAULT_POSE  # the stiff hold's PD target (DPC's)


@dataclass(frozen=True)
class FaultGate:
    """The fault gate: which events a deployed policy's network meets at once, and which it meets later, through
    another controller (metadata key ``hold_gate``, file ``hyperparams/hold_gate.yml``, ``g1fall export --hold-gate``).

    A stiff hold of the default pose keeps a robot up only after an actuator failure at a slow walk; after every push
    of the benchmark's forces and every failure at a faster walk it falls, and a held fall lands harder than a soft one
    from the event (results/hold_gate/README.md). And the walker itself walks on after an ankle actuator fails, at
    every speed, where every fall controller that takes over drops the robot (results/walker_gate/README.md). So
    :meth:`route` sends an event
    - "walker" for a fault of one of ``walker_faults``: the walker keeps control and the network takes over when the
      deployed fall detector fires, as on a robot without the gate;
    - "hold" for any other fault at a commanded walking speed ≤ ``max_speed``: DPC's command (:data:`HOLD_TARGET` with
      the fall-protection gains) until the gate's release rule (the policy's ``hold_release_rule``: the fall
      detector's keys) fires on the pelvis IMU, and then the network, with the history recorded under the hold
      (a_{t−1} = 0);
    - "network" for everything else (every push): the network at once.
    The robot knows the inputs at the event: its motor drivers report which actuator failed, its operator gave the
    command. The gate is scripted, not learned: trained to decide the hold itself (the hold action), a policy held
    after every event, pushes too, where a held fall lands harder; a policy with its own hold action s carries no gate.
    """

    max_speed: float = 0.2  # m/s: the commanded walking speed at or below which a fault is held
    walker_faults: tuple[str, ...] = ()  # actuators (BREAKABLE names) whose fault leaves the walker in control

    def __post_init__(self) -> None:
        if not (isinstance(self.max_speed, (int, float)) and not isinstance(self.max_speed, bool)
                and 0.0 <= self.max_speed <= 10.0):  # NaN included
            raise ValueError(f"bad hold gate max_speed {self.max_speed!r}; accepted: a number of m/s, 0 <= max_speed "
                             "<= 10")
        faults = self.walker_faults
        if isinstance(faults, str) or not isinstance(faults, (list, tuple)):
            raise ValueError(f"bad hold gate walker_faults {faults!r}; accepted: a list of actuator names "
                             f"({', '.join(BREAKABLE)})")
        for name in faults:
            if name not in BREAKABLE:
                raise ValueError(f"bad hold gate walker_faults entry {name!r}; accepted: {', '.join(BREAKABLE)}")
        if len(set(faults)) != len(faults):
            raise ValueError(f"hold gate walker_faults {list(faults)} names an actuator twice; accepted: each once")
        object.__setattr__(self, "walker_faults", tuple(faults))

    def route(self, broken: str, speed: float) -> str:
        """"walker", "hold" or "network" for an event: ``broken`` the failed actuator ("" for a push), ``speed`` the
        commanded walking speed (m/s)."""
        if not broken:
            return "network"
        if broken in self.walker_faults:
            return "walker"
        return "hold" if abs(speed) <= self.max_speed else "network"

    def to_json(self) -> str:
        """The ``hold_gate`` metadata entry (``walker_faults`` only when there are some: a gate without them writes
        what version 4 wrote)."""
        values: dict = {"max_speed": self.max_speed}
        if self.walker_faults:
            values["walker_faults"] = list(self.walker_faults)
        return json.dumps(values)

    @classmethod
    def from_json(cls, text: str) -> FaultGate:
        """From the ``hold_gate`` metadata entry; ValueError for anything but an object of the gate's keys."""
        try:
            values = json.loads(text)
        except (TypeError, ValueError):
            raise ValueError(f"hold_gate {text!r} is not JSON") from None
        if not isinstance(values, dict) or not {"max_speed"} <= set(values) <= {"max_speed", "walker_faults"}:
            raise ValueError(f"hold_gate {text!r}; accepted: {{\"max_speed\": m/s, \"walker_faults\": [actuator "
                             "names] (optional)}")
        return cls(**values)


class HoldActionLatch:
    """The hold action's latch: held from :meth:`reset` (every takeover) until the first s ≤ 0 (or NaN), released
    from then on; with ``hold_window`` k > 0, s counts only in the takeover's first k ticks and the release rule
    releases a hold that outlasts them. Without a hold action it is released from the start."""

    def __init__(self, actuation: Actuation):
        self.active = actuation.has_hold
        self.window = int(actuation.hold_window)
        self.held = self.active
        self.ticks = 0  # update() calls since the takeover

    def reset(self) -> None:
        self.held = self.active
        self.ticks = 0

    @property
    def reads_s(self) -> bool:
        """Whether the next :meth:`update` reads s: held, and inside the hold window (or without one)."""
        return self.held and not (self.window and self.ticks >= self.window)

    def update(self, s: float, rule_fired: bool = False) -> bool:
        """Whether the hold still holds after this tick's s and the release rule's verdict on this tick's state
        (``rule_fired`` counts only after the window; a release is for good). Call once per tick from the takeover."""
        if self.reads_s:
            self.held = s > 0
        elif self.held:
            self.held = not rule_fired
        self.ticks += 1
        return self.held


class ReleaseRule(Protocol):
    """What ends a hold: ``observe`` reads the pelvis IMU once per tick, True from the tick it fires
    (:class:`g1fall.bench.detector.FallDetector` with a release rule's thresholds)."""

    def reset(self) -> None: ...

    def observe(self, world: World) -> bool: ...


class ActionMapper:
    """A learned policy's action → PD command, tick by tick: the one implementation that the training env
    (:class:`g1fall.learn.env.G1FallEnv`) and the benchmark's learned controller
    (:class:`g1fall.bench.controllers.LearnedPolicy`) share, and what a robot-side runtime reproduces.

    :meth:`step` clips the action into :attr:`action` (its first 29 entries, :attr:`joint_action`, are the next
    observation's a_{t−1}) and returns the command: the soft mapping (:meth:`Actuation.command` with
    :attr:`soft_gains`), or, with a hold action while its latch (:attr:`latch`) holds, the stiff hold
    (:data:`HOLD_TARGET` with :attr:`hold_gains`) with the action zeroed, so that a_{t−1} is 0 until the release as
    at a takeover. s = a[29] is zeroed once read: a_{t−1} and the action-rate terms see the joint actions only.
    ``release``: the rule that lets go of a hold outlasting ``hold_window`` (read only on ticks that may release).
    The gains are the actuation's; the training env replaces them per episode (its gain randomisation).
    """

    def __init__(self, actuation: Actuation, release: ReleaseRule | None = None):
        self.actuation = actuation
        self.latch = HoldActionLatch(actuation)
        self.release = release
        self.soft_gains = actuation.gains()
        self.hold_gains = actuation.hold_gains()
        self.action = np.zeros(actuation.n_actions)
        self.joint_action = self.action[:NJ]  # a view
        self.target = np.empty(NJ)  # the soft mapping's target, rewritten every tick

    def reset(self) -> None:
        """A takeover: a_{t−1} = 0, and held again with a hold action."""
        self.action[:] = 0.0
        self.latch.reset()
        if self.release is not None:
            self.release.reset()

    def resting(self) -> Command:
        """The command before the first action: the stiff hold with a hold action, else the soft mapping at a = 0
        (what the PD holds while a first command is late)."""
        if self.latch.held:
            return HOLD_TARGET, self.hold_gains[0], self.hold_gains[1]
        return self.actuation.nominal(), self.soft_gains[0], self.soft_gains[1]

    def step(self, action: np.ndarray, world: World, live: bool = True) -> Command:
        """This tick's command for the policy's ``action``; ``live`` False: s cannot release the hold yet (the
        training env before its event: the benchmark hands over at the event, and the hold window starts there)."""
        a = self.action
        a[:] = action
        np.minimum(a, 1.0, out=a)  # np.clip without its Python wrapper (the same values, NaN included)
        np.maximum(a, -1.0, out=a)
        latch = self.latch
        if latch.active:
            if live and latch.held:  # the rule reads the IMU only while a hold may need it
                latch.update(a[NJ], self.release is not None and self.release.observe(world))
            if latch.held:  # the stiff hold, whatever a[:29]
                a[:] = 0.0
                return HOLD_TARGET, self.hold_gains[0], self.hold_gains[1]
            a[NJ] = 0.0
        return self.actuation.command(a, out=self.target), self.soft_gains[0], self.soft_gains[1]


# The soft crouch that the shipped action mapping gives at a = 0: the prior a learned policy starts from, and
# the scripted controller it must beat (learning must add something beyond its prior). Fixed here, whatever later
# policies' mappings become.
SCRIPTED_CROUCH = Actuation(action_scale=1.0, pd_gain_scale=1.0, leg_gain_scale=0.1, crouch=1.2)
# The paper's mapping: PD to the default pose + a with the fall-protection gains as they are; at a = 0 it is DPC's
# stiff hold, command for command (so its a = 0 controller is DPC, already a built-in).
PAPER_MAPPING = Actuation(action_scale=1.0, pd_gain_scale=1.0, leg_gain_scale=1.0, crouch=0.0)


@dataclass(frozen=True)
class RecurrentState:
    """The state a recurrent policy carries from tick to tick: an LSTM's hidden and cell states h and c, each
    float32 [layers, batch, hidden] (metadata ``recurrent_state``). The ONNX file takes them as the inputs
    :data:`RECURRENT_INPUTS` beside the history and returns the next ones as the outputs :data:`RECURRENT_OUTPUTS`
    after the action; the runtime feeds each tick's outputs back as the next tick's inputs and zeroes them at every
    takeover (:meth:`zeros`), as every training episode starts. The history input stays: the network reads its
    last row, the current observation, so that the runtime keeps one observation buffer for every policy."""

    layers: int
    hidden: int

    def __post_init__(self) -> None:
        for name, value, top in (("layers", self.layers, MAX_RECURRENT_LAYERS),
                                 ("hidden", self.hidden, MAX_RECURRENT_HIDDEN)):
            if not (isinstance(value, int) and not isinstance(value, bool) and 1 <= value <= top):
                raise ValueError(f"bad recurrent state {name} {value!r}; accepted: an integer 1..{top}")

    def zeros(self, batch: int = 1) -> tuple[np.ndarray, np.ndarray]:
        """(h, c) at a takeover."""
        return (np.zeros((self.layers, batch, self.hidden), dtype=np.float32),
                np.zeros((self.layers, batch, self.hidden), dtype=np.float32))

    def to_json(self) -> str:
        """The ``recurrent_state`` metadata entry: the shape and the names of the inputs and outputs."""
        return json.dumps({"layers": self.layers, "hidden": self.hidden, "inputs": list(RECURRENT_INPUTS),
                           "outputs": list(RECURRENT_OUTPUTS)})

    @classmethod
    def from_json(cls, text: str) -> RecurrentState:
        """From the ``recurrent_state`` metadata entry; ValueError (one line) for anything else."""
        accepted = (f'accepted: {{"layers": n, "hidden": n, "inputs": {json.dumps(list(RECURRENT_INPUTS))}, '
                    f'"outputs": {json.dumps(list(RECURRENT_OUTPUTS))}}}')
        try:
            values = json.loads(text)
        except (TypeError, ValueError):
            raise ValueError(f"recurrent_state {text!r} is not JSON; {accepted}") from None
        if (not isinstance(values, dict) or set(values) != {"layers", "hidden", "inputs", "outputs"}
                or values["inputs"] != list(RECURRENT_INPUTS) or values["outputs"] != list(RECURRENT_OUTPUTS)):
            raise ValueError(f"bad recurrent_state {text!r}; {accepted}")
        return cls(values["layers"], values["hidden"])


def onnx_metadata(actuation: Actuation, recurrent: RecurrentState | None = None) -> dict[str, str]:
    """The interface part of an exported policy's metadata: its action mapping spelled out per joint, the
    observation layout, the rates and, for a recurrent policy, its state (the exporter adds provenance)."""
    kp, kd = actuation.gains()
    hold_kp, hold_kd = actuation.hold_gains()
    return {
        **actuation.metadata(),
        "g1fall_version": ONNX_VERSION if recurrent is None else RECURRENT_VERSION,
        **({"recurrent_state": recurrent.to_json()} if recurrent is not None else {}),
        "default_pose": json.dumps(DEFAULT_POSE.tolist()),
        "nominal_pose": json.dumps(actuation.nominal().tolist()),
        "joint_names": json.dumps(list(JOINT_NAMES)),
        "kp": json.dumps(kp.tolist()),  # the soft mapping's (with a hold action: after the release)
        "kd": json.dumps(kd.tolist()),
        "n_actions": str(actuation.n_actions),
        **({"hold_target": json.dumps(HOLD_TARGET.tolist()), "hold_kp": json.dumps(hold_kp.tolist()),
            "hold_kd": json.dumps(hold_kd.tolist())} if actuation.has_hold else {}),
        "observation": OBSERVATION,
        "history": str(HISTORY),
        "policy_rate_hz": str(CONTROL_HZ),
        "pd_rate_hz": str(PD_HZ),
    }


def gate_metadata(gate: FaultGate, release_rule: Mapping) -> dict[str, str]:
    """The metadata of a gated policy (:class:`FaultGate`): the gate, the rule that releases its stiff hold (the
    detector's keys) and the hold's command, DPC's (default pose, the fall-protection gains)."""
    kp, kd = fall_pd_gains()
    return {"hold_gate": gate.to_json(), "hold_release_rule": json.dumps(dict(release_rule)),
            "hold_target": json.dumps(HOLD_TARGET.tolist()), "hold_kp": json.dumps(kp.tolist()),
            "hold_kd": json.dumps(kd.tolist())}
