"""The robot-side runtime of ``g1fall deploy``: walker → fall detector → fall policy, at 50 Hz, with the safety a
robot needs.

Each tick reads the newest ``LowState_`` into a kinematic copy of the model (:class:`StateWorld`: the pelvis IMU's
orientation and rate, the joints' positions and rates, through MuJoCo's kinematics), so that the walker
(:class:`g1fall.bench.controllers.Walker`), the fall detector, the observation history
(:func:`g1fall.bench.rollout.watch`, :func:`g1fall.contract.actor_obs`), the takeover
(:func:`g1fall.bench.rollout.take_over`) and the fall policy with its action mapping
(:class:`g1fall.bench.controllers.LearnedPolicy`, :class:`g1fall.contract.ActionMapper`) run the very code the
benchmark's ``--trigger detector`` runs on the simulated robot, and their PD command goes out as ``LowCmd_``.

Routes (:data:`ROUTES`), in the order a robot meets them: ``damping`` (Kp 0, the walker's Kd: no stiffness, motion
slowed) from the start and until the arm step; ``standing``: from the pose it was armed in to the default pose in
``stand_seconds``, with the walker's gains; ``walker`` until the fall detector fires; then ``network``, the fall
policy. A leg actuator whose driver reports an error goes through the policy's fault gate
(:class:`g1fall.contract.FaultGate`): ``walker`` (the detector still decides), ``hold`` (DPC's stiff hold until the
gate's release rule fires, then the network) or ``network`` at once, as the benchmark's gated policy meets the
same failure. ``stale`` (no ``LowState_`` for longer than ``stale_after`` s) and ``nonfinite`` (a non-finite reading
or command) send damping from that tick on, say so in one line, and stay there: a controller that lost the robot for
a moment does not take it back.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

import mujoco
import numpy as np

from g1fall.bench.controllers import DPC, LearnedPolicy, NonFiniteAction, PolicyError, Walker
from g1fall.bench.detector import DEFAULT_FILE, DetectorConfig, FallDetector, load_config, tilt_of
from g1fall.bench.rollout import take_over, watch
from g1fall.bench.scenarios import WALKER, command_for_speed
from g1fall.contract import HISTORY, N_OBS, ONNX_VERSION, actor_obs, onnx_session, walker_gains
from g1fall.robot.dds import Reading, RobotError, check_motor_order
from g1fall.sim.robot import BREAKABLE, CONTROL_DT, CONTROL_HZ, DEFAULT_POSE, JOINT_NAMES, NJ, World

ROUTES = ("damping", "standing", "walker", "hold", "network", "stale", "nonfinite")
STALE_AFTER = 0.05  # s without a LowState_ after which the runtime damps
STAND_SECONDS = 2.0  # s from the armed pose to the default pose
JOINT_MARGIN = 0.1  # rad a reading may lie outside the model's joint range (encoder noise, soft stops) at arming


def damping_gains() -> tuple[np.ndarray, np.ndarray]:
    """Damping: no stiffness, the walker's Kd (what the robot's damping mode does: limbs sink slowly)."""
    return np.zeros(NJ), walker_gains(WALKER)[1].copy()


class StateWorld(World):
    """The model posed from a ``LowState_``: what the controllers read of a :class:`World` (joints, pelvis
    orientation and body-frame rate, torso_link's orientation and rate, the failed actuators), from the robot's
    sensors. The base position and linear velocity are unknown to the robot and stay zero: nothing the
    controllers read depends on them."""

    def load(self, r: Reading) -> None:
        d = self.data
        d.qpos[:3] = (0.0, 0.0, self.stand_height)
        quat = r.quaternion / np.linalg.norm(r.quaternion)
        d.qpos[3:7] = quat
        self.q[:] = r.q
        d.qvel[:3] = 0.0
        d.qvel[3:6] = r.gyro  # a free joint's angular velocity is in its body frame, as the IMU's gyro
        self.qd[:] = r.dq
        mujoco.mj_kinematics(self.model, d)
        mujoco.mj_comPos(self.model, d)
        mujoco.mj_comVel(self.model, d)  # cvel: torso_link's rate through the waist joints
        self.alive[:] = np.where(r.motor_error != 0, 0.0, 1.0)


def check_policy(path: str | Path) -> LearnedPolicy:
    """The fall policy of an exported file, refused (:class:`RobotError`, one line) unless it is the contract's
    interface: the checks of :meth:`LearnedPolicy.from_onnx` plus the metadata's joint order, history and rate."""
    try:
        policy = LearnedPolicy.load(path)
    except PolicyError as exc:
        raise RobotError(str(exc)) from None
    meta = policy_metadata(path)
    if "joint_names" in meta:
        try:
            names = json.loads(meta["joint_names"])
        except ValueError:
            names = None
        if not isinstance(names, list) or tuple(names) != JOINT_NAMES:
            raise RobotError(f"policy '{path}' has joint_names {meta['joint_names'][:60]!r}; accepted: a g1fall "
                             "export (joints in the G1's motor order)")
    for key, want in (("history", str(HISTORY)), ("policy_rate_hz", str(CONTROL_HZ))):
        if key in meta and meta[key] != want:
            raise RobotError(f"policy '{path}' has {key} {meta[key][:60]!r}; accepted: {want}, the contract's")
    version = meta.get("g1fall_version", "1")
    if not (version.isdigit() and 1 <= int(version) <= int(ONNX_VERSION)):
        raise RobotError(f"policy '{path}' has g1fall_version {version[:60]!r}; accepted: 1..{ONNX_VERSION}")
    return policy


def policy_metadata(path: str | Path) -> dict[str, str]:
    return dict(onnx_session(path).get_modelmeta().custom_metadata_map)


class FallStack:
    """The decision of one tick, from a reading to a PD command: the routes of the module docstring, on the
    benchmark's controllers. No clock and no DDS here: :class:`Runtime` drives it."""

    def __init__(self, policy: LearnedPolicy, speed: float = 0.0, detector: DetectorConfig | None = None,
                 stand_seconds: float = STAND_SECONDS):
        check_motor_order()
        detector = load_config(DEFAULT_FILE) if detector is None else detector
        self.world = StateWorld()
        self.policy = policy
        self.speed = speed
        self.walker = Walker(WALKER)
        self.walker.set_command(command_for_speed(speed) if speed > 0 else 0.0)
        self.detector = FallDetector(detector)
        self.gate = policy.hold_gate
        self.hold = DPC()
        self.release = FallDetector(policy.release_rule) if policy.release_rule is not None else None
        self.watching = self.detector
        self.history = np.zeros((HISTORY, N_OBS), dtype=np.float32)
        self.route = "damping"
        self.damp = damping_gains()
        self.stand_ticks = max(1, int(round(stand_seconds / CONTROL_DT)))
        self._stand_from = DEFAULT_POSE.copy()
        self._k = 0
        self.failed: tuple[str, ...] = ()
        self.fault_route = ""
        self.action = np.zeros(policy.actuation.n_actions)
        self.fired = False

    # ------------------------------------------------------------------ transitions
    def check_pose(self) -> None:
        """:class:`RobotError` where a joint reads outside the model's range (a wrong motor map, a robot not in a
        pose to stand up from): checked at the arm step, before anything stiff is sent."""
        lo, hi = self.world.joint_range[:, 0] - JOINT_MARGIN, self.world.joint_range[:, 1] + JOINT_MARGIN
        bad = np.flatnonzero((self.world.q < lo) | (self.world.q > hi))
        if bad.size:
            i = int(bad[0])
            raise RobotError(f"joint {JOINT_NAMES[i]} reads {self.world.q[i]:.3f} rad, outside the model's range "
                             f"[{lo[i]:.3f}, {hi[i]:.3f}]; accepted: every joint inside its range (check the motor "
                             "order and the robot's pose) before arming")

    def arm(self) -> None:
        """Leave damping: stand up slowly from the pose the robot is in now."""
        if self.route != "damping":
            return
        self.check_pose()
        self._stand_from = self.world.q.copy()
        self._k = 0
        self.route = "standing"

    def damp_now(self, why: str) -> None:
        self.route = why

    def _start_walking(self) -> None:
        world = self.world
        self.walker.reset(world)
        self.detector.reset()
        self.watching = self.detector
        self.history[:] = actor_obs(world, np.zeros(NJ))
        self.route = "walker"

    def _fault(self) -> None:
        """A leg actuator newly reported failed: the gate's route for it (walker without a gate: the detector
        decides, as ``--trigger detector``)."""
        failed = tuple(n for n, a in zip(JOINT_NAMES, self.world.alive) if a == 0.0 and n in BREAKABLE)
        new = [n for n in failed if n not in self.failed]
        self.failed = failed
        if not new or self.route not in ("walker", "hold") or self.fault_route:
            return
        self.fault_route = self.gate.route(new[0], self.speed) if self.gate is not None else "walker"
        if self.fault_route == "hold":
            self.release.reset()
            self.watching = self.release
            self.route = "hold"
        elif self.fault_route == "network":
            self._take_over()

    def _take_over(self) -> None:
        take_over(self.world, self.policy, self.history)
        self.route = "network"

    # ------------------------------------------------------------------ one tick
    def step(self, reading: Reading, arm: bool = False) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """This tick's (target, Kp, Kd) for ``reading``; ``arm``: leave damping from this reading's pose
        (:meth:`arm`). A non-finite reading or command damps for good."""
        self.action[:] = 0.0
        self.fired = False
        if self.route in ("stale", "nonfinite"):
            return self._damping()
        if not reading.finite():
            self.route = "nonfinite"
            return self._damping()
        self.world.load(reading)
        if arm:
            self.arm()
        if self.route == "damping":
            return self._damping()
        if self.route == "standing":
            self._k += 1
            a = min(1.0, self._k / self.stand_ticks)
            kp, kd = self.walker.kp, self.walker.kd
            target = (1.0 - a) * self._stand_from + a * DEFAULT_POSE
            if self._k >= self.stand_ticks:
                self._start_walking()
            return target, kp, kd
        self._fault()
        if self.route in ("walker", "hold"):
            self.fired = watch(self.world, self.watching, self.history)  # history with a_{t-1} = 0, as the benchmark
            if self.fired:
                self._take_over()
        if self.route == "walker":
            command = self.walker.act(self.world)
        elif self.route == "hold":
            command = self.hold.act(self.world)
        else:
            try:
                command = self.policy.act(self.world)
            except NonFiniteAction:
                self.route = "nonfinite"
                return self._damping()
            self.action[:] = self.policy.action
        target, kp, kd = command
        if not (np.isfinite(target).all() and np.isfinite(kp).all() and np.isfinite(kd).all()):
            self.route = "nonfinite"
            return self._damping()
        return target, kp, kd

    def _damping(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        q = self.world.q
        return (q.copy() if np.isfinite(q).all() else DEFAULT_POSE.copy()), self.damp[0], self.damp[1]


# ---------------------------------------------------------------------------- the tick log
LOG_DTYPE = np.dtype([
    ("t", "f8"),  # s since the runtime started (monotonic)
    ("period", "f4"),  # s since the previous tick began
    ("compute", "f4"),  # s this tick took, reading to publishing
    ("state_age", "f4"),  # s since the newest LowState_ arrived (inf: none yet)
    ("state_tick", "u4"),  # that LowState_'s tick counter
    ("route", "u1"),  # index into ROUTES
    ("fired", "u1"),  # the detector (or the hold's release rule) fired this tick
    ("tilt", "f4"),  # pelvis tilt (rad)
    ("obs", "f4", (N_OBS,)),  # the contract's actor observation of this tick (a_{t-1}: the policy's, 0 before)
    ("action", "f4", (NJ,)),  # the fall policy's clipped action (0 on other routes)
    ("target", "f4", (NJ,)), ("kp", "f4", (NJ,)), ("kd", "f4", (NJ,)),
    ("q", "f4", (NJ,)), ("dq", "f4", (NJ,)), ("tau_est", "f4", (NJ,)),
    ("motor_error", "u4", (NJ,)),
])


class TickLog:
    """Every tick as one fixed-size record appended to ``ticks.bin`` (``LOG_DTYPE``, described in ``ticks.json``),
    flushed once a second: a run that is killed keeps all but its last second."""

    def __init__(self, folder: Path, info: dict):
        folder.mkdir(parents=True, exist_ok=True)
        self.folder = folder
        (folder / "ticks.json").write_text(json.dumps({
            **info, "routes": list(ROUTES), "joint_names": list(JOINT_NAMES), "control_hz": CONTROL_HZ,
            "dtype": [list(f) if len(f) == 2 else [f[0], f[1], list(f[2])] for f in LOG_DTYPE.descr]}, indent=1))
        self._file = open(folder / "ticks.bin", "wb")
        self.row = np.zeros(1, dtype=LOG_DTYPE)
        self.n = 0

    def write(self) -> None:
        self.row.tofile(self._file)
        self.n += 1
        if self.n % CONTROL_HZ == 0:
            self._file.flush()

    def close(self) -> None:
        self._file.close()


def read_log(folder: Path) -> tuple[dict, np.ndarray]:
    """(ticks.json, the records) of a tick log folder; :class:`RobotError` for anything else."""
    folder = Path(folder)
    try:
        info = json.loads((folder / "ticks.json").read_text())
        rows = np.fromfile(folder / "ticks.bin", dtype=LOG_DTYPE)
    except (OSError, ValueError) as exc:
        raise RobotError(f"cannot read tick log '{folder}' ({getattr(exc, 'strerror', None) or exc}); accepted: a "
                         "folder written by g1fall deploy (ticks.json, ticks.bin)") from None
    if not isinstance(info, dict) or info.get("routes") != list(ROUTES):
        raise RobotError(f"'{folder}/ticks.json' is not a g1fall deploy tick log of this version; accepted: a folder "
                         "written by g1fall deploy")
    return info, rows


def log_metrics(rows: np.ndarray) -> dict:
    """The runtime's figures from its tick log: tick compute time and loop period (median, p99, jitter), the
    routes' start times, the detector's takeover (time after the walker started, pelvis tilt then), the largest
    state age, and the actuation impulse the motor drivers' torque estimates give (Σ|τ|·dt per joint, N·m·s)."""
    out: dict = {"ticks": int(rows.size)}
    if not rows.size:
        return out
    period = rows["period"][1:].astype(np.float64)
    compute = rows["compute"].astype(np.float64)
    out["compute_ms"] = {"median": float(np.median(compute) * 1e3), "p99": float(np.percentile(compute, 99) * 1e3),
                         "max": float(compute.max() * 1e3)}
    if period.size:
        dev = np.abs(period - CONTROL_DT)
        out["period_ms"] = {"median": float(np.median(period) * 1e3), "p99": float(np.percentile(period, 99) * 1e3),
                            "std": float(period.std() * 1e3), "jitter_p99": float(np.percentile(dev, 99) * 1e3)}
    routes = [ROUTES[i] for i in rows["route"]]
    starts: dict[str, float] = {}
    for r, t in zip(routes, rows["t"].tolist()):
        starts.setdefault(r, t)
    out["route_start_s"] = starts
    if "walker" in starts and "network" in starts:
        k = routes.index("network")
        out["takeover_after_walk_start_s"] = starts["network"] - starts["walker"]
        out["tilt_at_takeover_rad"] = float(rows["tilt"][k])
    age = rows["state_age"][np.isfinite(rows["state_age"])]
    out["max_state_age_ms"] = float(age.max() * 1e3) if age.size else None
    live = np.isin(rows["route"], [ROUTES.index(r) for r in ("walker", "hold", "network")])
    out["actuation_impulse_tau_est"] = float(np.abs(rows["tau_est"][live]).sum() * CONTROL_DT) if live.any() else 0.0
    return out


# ---------------------------------------------------------------------------- the loop
class Link(Protocol):
    """What the loop needs of the DDS link (g1fall.robot.dds.Link; a fake in the tests)."""

    def latest(self, topic: str) -> tuple[object | None, float]: ...

    def send_command(self, msg) -> None: ...

    def send_route(self, route: str) -> None: ...


@dataclass
class Messages:
    """The message codec of the loop (``g1fall.robot.dds``'s functions; plain arrays in the tests)."""

    reading_of: Callable
    low_cmd: Callable
    state_topic: str


class Runtime:
    """The 50 Hz loop: newest state → :class:`FallStack` → ``LowCmd_`` (and the route), every tick logged.

    ``clock`` and ``sleep`` are the monotonic clock and its sleep (a test hands its own); ``say`` prints one line.
    """

    def __init__(self, stack: FallStack, link: Link, codec: Messages, log: TickLog | None = None,
                 stale_after: float = STALE_AFTER, clock: Callable[[], float] = time.monotonic,
                 sleep: Callable[[float], None] = time.sleep, say: Callable[[str], None] = print):
        if not 0 < stale_after <= 1.0:  # NaN included
            raise RobotError(f"bad stale limit {stale_after!r} s; accepted: 0 < limit <= 1")
        self.stack, self.link, self.codec, self.log = stack, link, codec, log
        self.stale_after = stale_after
        self.clock, self.sleep, self.say = clock, sleep, say
        self.t0 = clock()
        self._last_start = math.nan
        self._msg = None
        self.mode_machine = 0
        self.ticks = 0
        self.armed = False
        self._said = ""
        self._route = "damping"

    def fresh(self) -> bool:
        """Whether a LowState_ newer than the stale limit is there."""
        msg, at = self.link.latest(self.codec.state_topic)
        return msg is not None and self.clock() - at <= self.stale_after

    def tick(self, arm: bool = False) -> str:
        """One tick; ``arm``: leave damping now (once the state is fresh, and never on the first tick). Returns
        the route of this tick."""
        start = self.clock()
        stack = self.stack
        msg, at = self.link.latest(self.codec.state_topic)
        age = start - at
        reading = None
        if msg is not None:
            reading = self.codec.reading_of(msg)
            self.mode_machine = reading.mode_machine
        if age > self.stale_after and self.armed and stack.route not in ("stale", "nonfinite"):
            stack.damp_now("stale")
            self._tell(f"damping: no LowState_ for {age * 1e3:.0f} ms (limit {self.stale_after * 1e3:.0f} ms); "
                       "restart g1fall deploy to arm again")
        if reading is not None and stack.route not in ("stale", "nonfinite"):
            # the first command is always damping, whatever the arm step says: the robot (and the tick log) see
            # the runtime start where it promises to, and arming needs a state fresher than the stale limit
            arming = arm and self.ticks > 0 and stack.route == "damping" and age <= self.stale_after
            try:
                target, kp, kd = stack.step(reading, arm=arming)
            except RobotError as exc:  # a pose it must not stand up from: stay damped, say why
                self._tell(f"not armed: {exc}")
                target, kp, kd = stack._damping()
            self.armed |= stack.route != "damping"
        else:
            target, kp, kd = stack._damping()
        if stack.route != self._route:
            extra = f" (tilt {tilt_of(stack.world.projected_gravity()):.2f} rad)" if stack.route == "network" else ""
            if stack.route not in ("stale", "nonfinite"):
                self.say(f"route: {stack.route}{extra} at {start - self.t0:.2f} s")
            self._route = stack.route
        if stack.route == "nonfinite":
            self._tell("damping: a non-finite reading or command (NaN or infinity); restart g1fall deploy to arm "
                       "again")
        self._msg = self.codec.low_cmd(target, kp, kd, self.mode_machine, self._msg)
        self.link.send_command(self._msg)
        self.link.send_route(stack.route)
        self.ticks += 1
        if self.log is not None:
            self._log(start, age, reading, target, kp, kd)
        self._last_start = start
        return stack.route

    def _tell(self, line: str) -> None:
        if line != self._said:
            self.say(line)
            self._said = line

    def _log(self, start: float, age: float, reading: Reading | None, target, kp, kd) -> None:
        row = self.log.row[0]
        stack = self.stack
        row["t"] = start - self.t0
        row["period"] = start - self._last_start if math.isfinite(self._last_start) else 0.0
        row["state_age"] = age
        row["route"] = ROUTES.index(stack.route)
        row["fired"] = stack.fired
        if reading is not None:
            row["state_tick"] = reading.tick
            row["q"], row["dq"], row["tau_est"], row["motor_error"] = (reading.q, reading.dq, reading.tau_est,
                                                                        reading.motor_error)
            row["tilt"] = tilt_of(stack.world.projected_gravity())
            row["obs"] = actor_obs(stack.world, stack.policy.last_action if stack.route == "network" else
                                   np.zeros(NJ))
        row["action"] = stack.action[:NJ]
        row["target"], row["kp"], row["kd"] = target, kp, kd
        row["compute"] = self.clock() - start
        self.log.write()

    def run(self, seconds: float, arm: Callable[[], bool], stop: Callable[[], bool]) -> None:
        """Tick at 50 Hz on absolute deadlines for ``seconds`` (inf: until ``stop``); ``arm()`` says when to leave
        damping. A late tick is not made up: the next deadline is the next one still ahead."""
        period = CONTROL_DT
        next_at = self.clock()
        end = next_at + seconds
        while not stop() and self.clock() < end:
            self.tick(arm=not self.armed and arm())
            next_at += period
            now = self.clock()
            if next_at < now:
                next_at += math.ceil((now - next_at) / period) * period
            self.sleep(max(0.0, next_at - now))

    def damp_out(self, seconds: float = 0.5) -> None:
        """End in damping: damping commands for ``seconds`` (Ctrl-C, SIGTERM, the end of ``--seconds``)."""
        if self.stack.route not in ("stale", "nonfinite"):
            self.stack.damp_now("damping")
        end = self.clock() + seconds
        while self.clock() < end:
            self.tick()
            self.sleep(CONTROL_DT)


def plot_log(rows: np.ndarray, path: Path) -> None:
    """Pelvis tilt with the route under it, and the tick's compute time and period, against time."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = rows["t"] - (rows["t"][0] if rows.size else 0.0)
    fig, (ax1, ax2) = plt.subplots(2, 1, sharex=True, figsize=(9, 5))
    ax1.plot(t, rows["tilt"], color="k", lw=1, label="pelvis tilt (rad)")
    for i, name in enumerate(ROUTES):
        on = rows["route"] == i
        if on.any():
            ax1.fill_between(t, 0, 1, where=on, alpha=0.15, step="post", transform=ax1.get_xaxis_transform(),
                             label=name)
    ax1.legend(loc="upper left", fontsize=8, ncol=4)
    ax1.set_ylabel("tilt (rad)")
    ax2.plot(t, rows["compute"] * 1e3, lw=1, label="compute (ms)")
    ax2.plot(t, rows["period"] * 1e3, lw=1, label="period (ms)")
    ax2.set_xlabel("s")
    ax2.set_ylabel("ms")
    ax2.legend(loc="upper left", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
