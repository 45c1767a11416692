"""The algorithms under test, behind one small interface.

A controller runs at 50 Hz: ``act(world)`` returns a PD target with its gains, which
:meth:`g1fall.robot.World.step` applies for the next four 200 Hz physics steps. Zero gains give zero
torque, so ZTC is a PD with kp = kd = 0.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Mapping
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Protocol

import numpy as np

from g1fall.assets import walker_onnx
from g1fall.robot import BREAKABLE, DEFAULT_POSE, FALL_PD_SCALE, JOINT_NAMES, NJ, World

Command = tuple[np.ndarray, np.ndarray | float, np.ndarray | float]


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


_WALKER_CACHE: dict[str, tuple[object, np.ndarray, np.ndarray]] = {}


def _load_walker(name: str):
    """One onnxruntime session per walker and process (sessions are not picklable)."""
    if name not in _WALKER_CACHE:
        import onnxruntime as ort

        opts = ort.SessionOptions()
        opts.intra_op_num_threads = 1
        opts.inter_op_num_threads = 1
        sess = ort.InferenceSession(str(walker_onnx(name)), opts, providers=["CPUExecutionProvider"])
        meta = sess.get_modelmeta().custom_metadata_map
        dof = [n.removesuffix("_joint") for n in json.loads(meta["dof_names"])]
        if tuple(dof) != JOINT_NAMES:
            raise RuntimeError(f"walker '{name}' joint order differs from the G1 model")
        kp = np.array(json.loads(meta["kp"]))
        kd = np.array(json.loads(meta["kd"]))
        _WALKER_CACHE[name] = (sess, kp, kd)
    return _WALKER_CACHE[name]


def walker_gains(name: str = "fastsac") -> tuple[np.ndarray, np.ndarray]:
    _, kp, kd = _load_walker(name)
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

    target = nominal + ``action_scale`` · a with nominal = default pose + ``crouch`` · CROUCH_DIRECTION;
    gains = fall-protection PD × ``pd_gain_scale`` (× ``leg_gain_scale`` on leg joints), Kd × √scale.
    A crouched nominal with soft legs makes the untrained policy a soft crouch, which falls with less
    motion energy than DPC's stiff default pose (README, "Training experiments").
    """

    action_scale: float = 1.0
    pd_gain_scale: float = 1.0
    leg_gain_scale: float = 1.0
    crouch: float = 0.0

    @classmethod
    def from_mapping(cls, values: Mapping) -> Actuation:
        """From a run's ``env:`` block or ONNX metadata (strings); missing keys keep their defaults."""
        return cls(**{k: float(values[k]) for k in asdict(cls()) if k in values})

    def nominal(self) -> np.ndarray:
        return DEFAULT_POSE + self.crouch * CROUCH_DIRECTION

    def gains(self) -> tuple[np.ndarray, np.ndarray]:
        kp, kd = fall_pd_gains(self.pd_gain_scale)
        leg = np.where(LEGS, self.leg_gain_scale, 1.0)
        return kp * leg, kd * np.sqrt(leg)

    def metadata(self) -> dict[str, str]:
        return {k: repr(v) for k, v in asdict(self).items()}


# The soft crouch that the shipped action mapping gives at a = 0: the prior a learned policy starts from, and
# the scripted controller it must beat (issue #13). Fixed here, whatever later policies' mappings become.
SCRIPTED_CROUCH = Actuation(action_scale=1.0, pd_gain_scale=1.0, leg_gain_scale=0.1, crouch=1.2)


class Crouch:
    """A scripted soft crouch: PD to the crouched nominal pose with soft legs, i.e. a learned policy's
    action mapping held at a = 0 (default: :data:`SCRIPTED_CROUCH`)."""

    name = "crouch"

    def __init__(self, actuation: Actuation = SCRIPTED_CROUCH):
        self.actuation = actuation
        self.target = actuation.nominal()
        self.kp, self.kd = actuation.gains()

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
        self.sess, self.kp, self.kd = _load_walker(walker)
        self.command = np.array([vx, vy, yaw_rate], dtype=np.float64)
        self.obs = np.zeros((1, 100), dtype=np.float32)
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
            self.phase[:] = np.fmod(self.phase + 2 * np.pi * 0.02 + np.pi, 2 * np.pi) - np.pi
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
        a = self.sess.run(None, {"actor_obs": self.obs})[0][0].astype(np.float64)
        np.clip(a, -100.0, 100.0, out=a)
        self.last_action[:] = a
        return DEFAULT_POSE + 0.25 * a, self.kp, self.kd

    def snapshot(self) -> tuple:
        return self.command.copy(), self.last_action.copy(), self.phase.copy(), self._was_standing

    def restore(self, snap: tuple) -> None:
        self.command[:], self.last_action[:], self.phase[:], self._was_standing = (
            snap[0], snap[1], snap[2], snap[3],
        )


class LearnedPolicy:
    """Our fall policy as deployed: last 10 actor observations → action → PD command (its :class:`Actuation`).

    Sees proprioception only (the adaptation module, never privileged input). Built from an exported
    ONNX file, a run folder (best model if present, else final) or an in-memory deployment module.
    """

    name = "ours"

    def __init__(self, run: Callable[[np.ndarray], np.ndarray], actuation: Actuation = Actuation()):
        from g1fall.env import HISTORY, N_OBS

        self._run = run
        self.actuation = actuation
        self.nominal = actuation.nominal()
        self.kp, self.kd = actuation.gains()
        self.history = np.zeros((1, HISTORY, N_OBS), dtype=np.float32)
        self.last_action = np.zeros(NJ)

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_module(cls, module, actuation: Actuation = Actuation()) -> LearnedPolicy:
        import torch

        module.eval()

        def run(history: np.ndarray) -> np.ndarray:
            with torch.no_grad():
                return module(torch.as_tensor(history)).numpy()[0].astype(np.float64)

        return cls(run, actuation)

    @classmethod
    def from_onnx(cls, path: str | Path) -> LearnedPolicy:
        """From an exported file; :class:`PolicyError` (one line) for a file that is not a readable ONNX model
        with the g1fall interface: input ``history`` [batch, 10, 92], output [batch, 29], a finite
        ``action_scale`` and the other :class:`Actuation` values in the metadata."""
        import onnxruntime as ort

        from g1fall.env import HISTORY, N_OBS

        opts = ort.SessionOptions()
        opts.intra_op_num_threads = 1
        opts.inter_op_num_threads = 1
        opts.log_severity_level = 4  # onnxruntime's own log lines would break the one-line error
        try:
            sess = ort.InferenceSession(str(path), opts, providers=["CPUExecutionProvider"])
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
            raise PolicyError(f"'{path}' has bad actuation metadata {bad}; accepted: numbers, as g1fall export "
                              "writes them") from None
        values = asdict(actuation)
        if not all(np.isfinite(v) for v in values.values()) or actuation.action_scale <= 0:
            raise PolicyError(f"'{path}' has bad actuation metadata {values}; accepted: finite numbers, "
                              "action_scale > 0")
        inputs, outputs = sess.get_inputs(), sess.get_outputs()
        if len(inputs) != 1 or inputs[0].name != "history":
            raise PolicyError(f"'{path}' has inputs {[i.name for i in inputs]}; a g1fall policy takes one input "
                              f"'history' [1, {HISTORY}, {N_OBS}]")
        shape = inputs[0].shape
        if list(shape[1:]) != [HISTORY, N_OBS]:
            raise PolicyError(f"'{path}' expects input {shape}, the G1 observation history is [1, {HISTORY}, {N_OBS}]")
        if len(outputs) < 1 or list(outputs[0].shape[1:]) != [NJ]:
            raise PolicyError(f"'{path}' returns {[o.shape for o in outputs]}; a g1fall policy returns one action "
                              f"[1, {NJ}]")
        return cls(lambda h: sess.run(None, {"history": h})[0][0].astype(np.float64), actuation)

    @classmethod
    def load(cls, path: str | Path) -> LearnedPolicy:
        """From ``.onnx`` or a ``g1fall train`` run folder; :class:`PolicyError` for anything else."""
        path = Path(path)
        if path.suffix == ".onnx" and path.is_file():
            return cls.from_onnx(path)
        if path.is_dir():
            from g1fall.export import load_run, run_actuation

            return cls.from_module(load_run(path), run_actuation(path))
        if path.exists():
            raise PolicyError(f"bad policy '{path}': neither an .onnx file nor a folder; accepted: an exported .onnx "
                              "file or a g1fall train run folder")
        raise PolicyError(f"policy '{path}' not found; accepted: an exported .onnx file or a g1fall train run folder")

    # ------------------------------------------------------------------ control
    def reset(self, world: World) -> None:
        from g1fall.env import actor_obs

        self.last_action[:] = 0.0
        self.history[0, :] = actor_obs(world, self.last_action)

    def takeover(self, history: np.ndarray) -> None:
        """Start from the observations recorded before the event (a_{t−1} = 0), as in training."""
        self.history[0] = history

    def act(self, world: World) -> Command:
        from g1fall.env import actor_obs

        self.history[0, :-1] = self.history[0, 1:]
        actor_obs(world, self.last_action, self.history[0, -1])
        a = np.clip(self._run(self.history), -1.0, 1.0)
        self.last_action[:] = a
        return self.nominal + self.actuation.action_scale * a, self.kp, self.kd


class PolicyError(ValueError):
    """A policy file or folder that cannot be used; one-line message."""
