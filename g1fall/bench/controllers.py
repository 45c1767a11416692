"""The algorithms under test, behind one small interface.

A controller runs at 50 Hz: ``act(world)`` returns a PD target with its gains, which
:meth:`g1fall.sim.robot.World.step` applies for the next four 200 Hz physics steps. Zero gains give zero
torque, so ZTC is a PD with kp = kd = 0.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import asdict
from functools import lru_cache
from pathlib import Path
from typing import Protocol

import numpy as np
import onnxruntime as ort

from g1fall.bench.detector import DetectorConfig, config_of, hold_release
from g1fall.contract import (
    HISTORY,
    N_OBS,
    ONNX_INPUT,
    RECURRENT_INPUTS,
    RECURRENT_OUTPUTS,
    SCRIPTED_CROUCH,
    ActionMapper,
    Actuation,
    Command,
    FaultGate,
    RecurrentState,
    actor_obs,
    fall_pd_gains,
    onnx_session,
    walker_gains,
    walker_session,
)
from g1fall.sim.robot import CONTROL_DT, DEFAULT_POSE, NJ, World


class NonFiniteAction(FloatingPointError):
    """A learned policy's network returned NaN or infinity: the rollout ends there and counts as unstable (a PD
    target of NaN would otherwise reach MuJoCo, which zeroes a bad control silently: a limp robot, finite
    metrics)."""


class Controller(Protocol):
    name: str

    def reset(self, world: World) -> None: ...

    def act(self, world: World) -> Command: ...


class ZTC:
    """Zero Torque Control: every joint limp."""

    name = "ztc"

    def reset(self, world: World) -> None:
        pass

    def act(self, world: World) -> Command:
        return DEFAULT_POSE, 0.0, 0.0


class DPC:
    """Default Position Control: PD to the default pose with the fall-protection gains."""

    name = "dpc"

    def __init__(self, kp: np.ndarray | None = None, kd: np.ndarray | None = None):
        self.kp = fall_pd_gains()[0] if kp is None else kp
        self.kd = fall_pd_gains()[1] if kd is None else kd

    def reset(self, world: World) -> None:
        pass

    def act(self, world: World) -> Command:
        return DEFAULT_POSE, self.kp, self.kd


class BoundSession:
    """An ONNX session bound once to a fixed input and output buffer: :meth:`run` fills nothing new per call
    (``sess.run`` builds its feed and output per call, about half of the walker's per-tick cost) and returns
    the same numbers as ``sess.run``. With a recurrent ``state`` (:class:`~g1fall.contract.RecurrentState`) the
    state's inputs and outputs are bound too, and each run's outputs become the next run's inputs
    (:meth:`reset_state` zeroes them: a takeover)."""

    def __init__(self, sess: ort.InferenceSession, input_shape: tuple[int, ...], n_out: int = NJ,
                 outputs: tuple[str, ...] | None = None, state: RecurrentState | None = None):
        self.input = np.zeros(input_shape, dtype=np.float32)  # fill this, then run()
        names = outputs or (sess.get_outputs()[0].name,)  # default: the first output only
        self.outputs = [np.zeros((input_shape[0], n_out), dtype=np.float32) for _ in names]  # in the order of names
        self.output = self.outputs[0]
        self._binding = sess.io_binding()
        # CPU OrtValues over numpy arrays share their memory: writing self.input is writing the bound input
        self._binding.bind_ortvalue_input(sess.get_inputs()[0].name, ort.OrtValue.ortvalue_from_numpy(self.input))
        for name, out in zip(names, self.outputs):
            self._binding.bind_ortvalue_output(name, ort.OrtValue.ortvalue_from_numpy(out))
        # the recurrent state: separate buffers in and out (a run must not read what it is writing)
        self.state_in = state.zeros(input_shape[0]) if state is not None else ()
        self.state_out = state.zeros(input_shape[0]) if state is not None else ()
        for name, buf in zip(RECURRENT_INPUTS, self.state_in):
            self._binding.bind_ortvalue_input(name, ort.OrtValue.ortvalue_from_numpy(buf))
        for name, buf in zip(RECURRENT_OUTPUTS, self.state_out):
            self._binding.bind_ortvalue_output(name, ort.OrtValue.ortvalue_from_numpy(buf))
        self.sess = sess

    def run(self) -> np.ndarray:
        """Run the network; every bound output is refreshed (the recurrent state carried on), the first is
        returned."""
        self.sess.run_with_iobinding(self._binding)
        for carried, new in zip(self.state_in, self.state_out):
            carried[...] = new
        return self.output

    def reset_state(self) -> None:
        """The recurrent state at a takeover: zeros (nothing without one)."""
        for carried in self.state_in:
            carried[...] = 0.0


class Crouch:
    """A scripted soft crouch: PD to the crouched nominal pose with soft legs, i.e. a learned policy's
    action mapping held at a = 0 (default: :data:`SCRIPTED_CROUCH`). As a gated policy's a = 0 controller it
    carries that policy's :class:`FaultGate` and release rule, which the benchmark applies to both alike."""

    name = "crouch"

    def __init__(self, actuation: Actuation = SCRIPTED_CROUCH, hold_gate: FaultGate | None = None,
                 release_rule: DetectorConfig | None = None):
        self.actuation = actuation
        self.target = actuation.nominal()
        self.kp, self.kd = actuation.gains()
        self.hold_gate = hold_gate
        self.release_rule = release_rule

    def reset(self, world: World) -> None:
        pass

    def act(self, world: World) -> Command:
        return self.target, self.kp, self.kd


class Walker:
    """A holosoma G1 locomotion policy (ONNX) with a velocity command; the paper's Baseline.

    Observation (100, terms in alphabetical order): last action (29), base angular velocity ×0.25 (3),
    yaw-rate command (1), vx/vy command (2), cos phase (2), q − default (29), q̇ ×0.05 (29),
    projected gravity (3), sin phase (2). Target = default + 0.25·clip(a, ±100).
    """

    name = "baseline"

    def __init__(self, walker: str = "fastsac", vx: float = 0.0, vy: float = 0.0, yaw_rate: float = 0.0):
        self.walker = walker
        self.net = BoundSession(walker_session(walker), (1, 100))
        self.kp, self.kd = walker_gains(walker)
        self.command = np.array([vx, vy, yaw_rate], dtype=np.float64)
        self.obs = self.net.input
        self.last_action = np.zeros(NJ)
        self.phase = np.array([0.0, np.pi])
        self._was_standing = True

    def set_command(self, vx: float, vy: float = 0.0, yaw_rate: float = 0.0) -> None:
        self.command[:] = (vx, vy, yaw_rate)

    def reset(self, world: World) -> None:
        self.last_action[:] = 0.0
        self.phase[:] = (0.0, np.pi)
        self._was_standing = True

    def _advance_phase(self) -> None:
        standing = abs(self.command[0]) < 0.01 and abs(self.command[1]) < 0.01 and abs(self.command[2]) < 0.01
        if standing:
            self.phase[:] = np.pi
        elif self._was_standing:
            self.phase[:] = (0.0, np.pi)
        else:
            self.phase[:] = np.fmod(self.phase + 2 * np.pi * CONTROL_DT + np.pi, 2 * np.pi) - np.pi
        self._was_standing = standing

    def act(self, world: World) -> Command:
        self._advance_phase()
        d, o = world.data, self.obs[0]
        o[0:29] = self.last_action
        o[29:32] = d.qvel[3:6] * 0.25
        o[32] = self.command[2]
        o[33:35] = self.command[:2]
        o[35:37] = np.cos(self.phase)
        o[37:66] = world.q - DEFAULT_POSE
        o[66:95] = world.qd * 0.05
        o[95:98] = world.projected_gravity()
        o[98:100] = np.sin(self.phase)
        a = self.last_action
        a[:] = self.net.run()[0]
        np.minimum(a, 100.0, out=a)  # np.clip(a, -100, 100) without its Python wrapper
        np.maximum(a, -100.0, out=a)
        return DEFAULT_POSE + 0.25 * a, self.kp, self.kd

    def snapshot(self) -> tuple:
        return self.command.copy(), self.last_action.copy(), self.phase.copy(), self._was_standing

    def restore(self, snap: tuple) -> None:
        self.command[:], self.last_action[:], self.phase[:], self._was_standing = (
            snap[0], snap[1], snap[2], snap[3],
        )


@lru_cache(maxsize=8)
def _policy_session(path: str, mtime_ns: int, size: int) -> ort.InferenceSession:
    """One session per policy file and process: ``run_config`` builds its controllers for every config, and the
    file is read and its session opened once instead (4 ms for the shipped network; more for a larger one).
    Keyed on the file's mtime and size too, so that a file rewritten in place is read again."""
    return onnx_session(path)


class LearnedPolicy:
    """Our fall policy as deployed: last 10 actor observations → action → PD command (its :class:`Actuation`).

    Sees proprioception only (the adaptation module, never privileged input). ``run`` maps the history
    [1, 10, 92] to an action [29] ([30] with a hold action): an exported ONNX file (:meth:`from_onnx`, what
    the benchmark evaluates), or an in-memory network while training (``g1fall.learn.export.policy_of_model``).
    ``run_fault``, when given, is the fault network: it acts instead from the first tick at which an actuator of the
    robot has failed (a push never meets it; the robot's motor drivers report a failure, as the gate's route needs).
    ``reset_state``, when given, resets a recurrent network's state at every takeover (:meth:`reset`): a network
    whose ``run`` carries a state (:class:`~g1fall.contract.RecurrentState`).
    """

    name = "ours"

    def __init__(
        self, run: Callable[[np.ndarray], np.ndarray], actuation: Actuation = Actuation(),
        history: np.ndarray | None = None, release_rule: DetectorConfig | None = None,
        hold_gate: FaultGate | None = None, run_fault: Callable[[np.ndarray], np.ndarray] | None = None,
        reset_state: Callable[[], None] | None = None,
    ):
        if hold_gate is not None and actuation.has_hold:
            raise PolicyError("a policy with a hold action (leg_gain_max > 0) carries no hold gate; accepted: one of "
                              "the two")
        if run_fault is not None and actuation.has_hold:
            raise PolicyError("a policy with a hold action (leg_gain_max > 0) carries no fault network; accepted: one "
                              "network")
        self._run = run
        self._run_fault = run_fault
        self._reset_state = reset_state
        self.actuation = actuation
        # the events met with DPC's stiff hold first (the benchmark runs that hold: ``--trigger hold`` for them),
        # and the rule that releases it (the gate's; or the hold window's, which defaults to hyperparams/release.yml)
        self.hold_gate = hold_gate
        self.release_rule = release_rule
        # action -> PD command, with the hold action's latch (held from each takeover until the first s <= 0) and
        # the release rule that lets go of a hold outlasting the hold window: the training env's own mapper
        self.mapper = ActionMapper(actuation, hold_release(actuation, release_rule))
        self.latch = self.mapper.latch
        # [1, 10, 92] float32; ``history`` lets the caller hand its network's input buffer (no copy per tick)
        self.history = np.zeros((1, HISTORY, N_OBS), dtype=np.float32) if history is None else history
        self.action = self.mapper.action  # the clipped action (with the hold action: zeroed while held)
        self.last_action = self.mapper.joint_action  # a view: the observation's a_{t-1}

    @property
    def recurrent(self) -> bool:
        """Whether the network carries a state from tick to tick (reset at every takeover)."""
        return self._reset_state is not None

    @property
    def has_fault_network(self) -> bool:
        """Whether a second network acts once an actuator has failed (a file with ``fault_output``)."""
        return self._run_fault is not None

    @property
    def soft_gains(self) -> tuple[np.ndarray, np.ndarray]:
        """The soft mapping's (Kp, Kd): the gains after the hold action's release, or always without one."""
        return self.mapper.soft_gains

    @property
    def hold_gains(self) -> tuple[np.ndarray, np.ndarray]:
        """The hold action's stiff hold (Kp, Kd) (the soft gains without a hold action)."""
        return self.mapper.hold_gains

    @property
    def kp(self) -> np.ndarray:
        """The soft mapping's Kp (the gains after the hold's release, or always without a hold action)."""
        return self.soft_gains[0]

    @property
    def kd(self) -> np.ndarray:
        return self.soft_gains[1]

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_onnx(cls, path: str | Path) -> LearnedPolicy:
        """From an exported file; :class:`PolicyError` (one line) for a file that is not a readable ONNX model
        with the g1fall interface: input ``history`` [batch, 10, 92], output [batch, 29] ([batch, 30] with
        ``leg_gain_max`` > 0), a finite ``action_scale`` and the other :class:`Actuation` values in the metadata."""
        try:
            stat = Path(path).stat()
            sess = _policy_session(str(Path(path).resolve()), stat.st_mtime_ns, stat.st_size)
        except Exception as exc:  # truncated, text, not ONNX: onnxruntime raises its own exception types
            first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
            raise PolicyError(f"cannot read '{path}' as an ONNX model ({first[:200]}); accepted: a file written "
                              "by g1fall export") from None
        meta = sess.get_modelmeta().custom_metadata_map
        if "action_scale" not in meta:
            raise PolicyError(f"'{path}' is not a g1fall policy export (no action_scale metadata)")
        try:
            actuation = Actuation.from_mapping(meta)
        except ValueError:
            bad = {k: meta[k] for k in asdict(Actuation()) if k in meta}
            raise PolicyError(f"'{path}' has bad actuation metadata {bad}; accepted: numbers (leg_gain_max 0 or "
                              ">= leg_gain_scale), as g1fall export writes them") from None
        values = asdict(actuation)
        if not all(np.isfinite(v) for v in values.values()) or actuation.action_scale <= 0:
            raise PolicyError(f"'{path}' has bad actuation metadata {values}; accepted: finite numbers, "
                              "action_scale > 0")
        inputs, outputs = sess.get_inputs(), sess.get_outputs()
        state = None
        if "recurrent_state" in meta:
            try:
                state = RecurrentState.from_json(meta["recurrent_state"])
            except ValueError as exc:
                raise PolicyError(f"'{path}': bad metadata: {exc}") from None
            expected = [ONNX_INPUT, *RECURRENT_INPUTS]
            shape = [state.layers, None, state.hidden]
            if ([i.name for i in inputs] != expected or [o.name for o in outputs[1:]] != list(RECURRENT_OUTPUTS)
                    or any([d if isinstance(d, int) else None for d in t.shape] != shape
                           for t in (*inputs[1:], *outputs[1:]))):
                raise PolicyError(f"'{path}' has inputs {[(i.name, i.shape) for i in inputs]} and outputs "
                                  f"{[(o.name, o.shape) for o in outputs]}; a recurrent g1fall policy takes "
                                  f"{expected} and returns the action and {list(RECURRENT_OUTPUTS)}, the state "
                                  f"[{state.layers}, batch, {state.hidden}] as its recurrent_state metadata says")
            if "fault_output" in meta:
                raise PolicyError(f"'{path}' has both a recurrent state and a fault network; accepted: one network, "
                                  "as g1fall export writes it")
        elif len(inputs) != 1 or inputs[0].name != ONNX_INPUT:
            raise PolicyError(f"'{path}' has inputs {[i.name for i in inputs]}; a g1fall policy takes one input "
                              f"'{ONNX_INPUT}' [1, {HISTORY}, {N_OBS}]")
        shape = inputs[0].shape
        if list(shape[1:]) != [HISTORY, N_OBS]:
            raise PolicyError(f"'{path}' expects input {shape}, the G1 observation history is [1, {HISTORY}, {N_OBS}]")
        n_act = actuation.n_actions
        if inputs[0].type != "tensor(float)" or any(o.type != "tensor(float)" for o in outputs):
            raise PolicyError(f"'{path}' has input type {inputs[0].type} and output types {[o.type for o in outputs]}; "
                              "a g1fall policy takes and returns float32 (tensor(float))")
        if len(outputs) < 1 or list(outputs[0].shape[1:]) != [n_act]:
            raise PolicyError(f"'{path}' returns {[o.shape for o in outputs]}; a g1fall policy returns one action "
                              f"[1, {n_act}]" + (" (leg_gain_max > 0: with the hold action)" if n_act > NJ else ""))
        fault_output = meta.get("fault_output")
        names = [o.name for o in outputs]
        if fault_output is not None:
            if actuation.has_hold:
                raise PolicyError(f"'{path}' has both a hold action (leg_gain_max {actuation.leg_gain_max:g}) and a "
                                  "fault network; accepted: one network, as g1fall export writes it")
            if fault_output not in names[1:] or list(outputs[names.index(fault_output)].shape[1:]) != [n_act]:
                raise PolicyError(f"'{path}' names fault_output {fault_output!r} but returns "
                                  f"{[(o.name, o.shape) for o in outputs]}; accepted: a second output of that name, "
                                  f"[1, {n_act}], as g1fall export writes it")
        gate = None
        if "hold_gate" in meta:
            if actuation.has_hold:
                raise PolicyError(f"'{path}' has both a hold action (leg_gain_max {actuation.leg_gain_max:g}) and a "
                                  "hold_gate; accepted: one of the two, as g1fall export writes them")
            try:
                gate = FaultGate.from_json(meta["hold_gate"])
            except ValueError as exc:
                raise PolicyError(f"'{path}': bad metadata: {exc}") from None
        rule = None
        if actuation.releases_by_rule or gate is not None:
            why = f"hold_window {actuation.hold_window:g}" if gate is None else "a hold_gate"
            try:
                rule_json = json.loads(meta["hold_release_rule"])
            except (KeyError, TypeError, ValueError):
                raise PolicyError(f"'{path}' has {why} but no readable hold_release_rule metadata; accepted: the "
                                  "release rule's keys as JSON, as g1fall export writes them") from None
            try:  # the limits a rule file is held to (export writes only rules read from such files)
                rule = config_of(rule_json, f"'{path}' (hold_release_rule metadata)")
            except ValueError as exc:
                raise PolicyError(str(exc)) from None
        net = BoundSession(sess, (1, HISTORY, N_OBS), n_act,
                           outputs=(names[0], fault_output) if fault_output is not None else None, state=state)

        def run(history: np.ndarray) -> np.ndarray:
            if history is not net.input:  # the policy's own history is the bound input itself
                net.input[:] = history
            try:
                return net.run()[0]
            except Exception as exc:  # onnxruntime's own exception types: a node that fails on this input
                first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
                raise PolicyError(f"policy '{path}' failed at run time ({first[:200]}); accepted: a file written "
                                  "by g1fall export") from None

        run(np.zeros((1, HISTORY, N_OBS), dtype=np.float32))  # a network that cannot run fails here, in one line
        net.reset_state()

        def run_fault(history: np.ndarray) -> np.ndarray:
            run(history)  # one onnxruntime call computes both outputs
            return net.outputs[1][0]

        return cls(run, actuation, history=net.input, release_rule=rule, hold_gate=gate,
                   run_fault=run_fault if fault_output is not None else None,
                   reset_state=net.reset_state if state is not None else None)

    @classmethod
    def load(cls, path: str | Path) -> LearnedPolicy:
        """From an exported ``.onnx`` file; :class:`PolicyError` for anything else. (A training run folder is
        exported first, by ``g1fall.learn.export``: the benchmark always evaluates the file that would ship.)"""
        path = Path(path)
        if path.suffix == ".onnx" and path.is_file():
            return cls.from_onnx(path)
        if path.is_dir():
            raise PolicyError(f"policy '{path}' is a folder; accepted: an exported .onnx file (g1fall export, or "
                              "a run folder given on the command line, which exports it)")
        if path.exists():
            raise PolicyError(f"bad policy '{path}': neither an .onnx file nor a folder; accepted: an exported .onnx "
                              "file or a g1fall train run folder")
        raise PolicyError(f"policy '{path}' not found; accepted: an exported .onnx file or a g1fall train run folder")

    # ------------------------------------------------------------------ control
    def reset(self, world: World) -> None:
        self.mapper.reset()
        if self._reset_state is not None:
            self._reset_state()
        self.history[0, :] = actor_obs(world, self.last_action)

    def takeover(self, history: np.ndarray) -> None:
        """Start from the observations recorded before the event (a_{t−1} = 0), as in training."""
        self.history[0] = history

    def act(self, world: World) -> Command:
        h = self.history[0]
        h[:-1] = h[1:]
        actor_obs(world, self.last_action, h[-1])
        # the fault network once an actuator has failed (world.alive: 0 for a broken joint), else the push network
        faulted = self._run_fault is not None and world.alive.min() < 1.0
        action = (self._run_fault if faulted else self._run)(self.history)
        if not np.isfinite(action).all():
            raise NonFiniteAction(f"non-finite action from policy {self.name}")
        return self.mapper.step(action, world)


class PolicyError(ValueError):
    """A policy file or folder that cannot be used; one-line message."""
