"""``g1fall sim-bridge``: a simulated G1 on the robot's DDS topics, so that ``g1fall deploy`` runs sim-to-sim.

At the physics rate (200 Hz, in real time) the bridge applies the newest ``LowCmd_`` as the robot's motor
controllers do, τ = Kp·(q* − q) + Kd·(q̇* − q̇) + τ_ff inside the effort limit (:meth:`g1fall.sim.robot.World.step`
with :meth:`~g1fall.sim.robot.World.set_feedforward`; a command whose CRC is wrong is dropped, as the robot drops
it; a motor whose mode is 0 gets no torque), steps the benchmark's world and publishes ``LowState_`` (pelvis IMU,
motor states; a failed actuator reports error bit 1 and gives no torque).

One rollout of one benchmark config: the robot hangs on a gantry (its pelvis held at standing height, level) at the
config's initial pose, joint noise included, until the runtime's route (``rt/g1fall/route``) says the walker runs;
from then the scenario's timing is the benchmark's (:func:`g1fall.bench.rollout.pre_event`: the same seeded event
tick), its push or actuator failure comes (:func:`g1fall.bench.rollout.apply_event`) and its window is recorded with
the benchmark's :class:`~g1fall.bench.metrics.Recorder`. Rollout files gather in ``out/rollouts/``; the benchmark's
result files (``raw/``, ``summary.json``, ...) over all of them are written after each rollout under the label
``deploy``, for ``g1fall report`` and beside ``g1fall deploy-sim``'s.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from g1fall.bench.benchmark import aggregate, save_result, write_summary
from g1fall.bench.metrics import Recorder
from g1fall.bench.rollout import apply_event, n_ticks
from g1fall.bench.scenarios import EVENT_JITTER, JOINT_NOISE, PRE_EVENT, Config
from g1fall.robot import dds
from g1fall.robot.dds import RobotError
from g1fall.sim.robot import DECIMATION, DEFAULT_POSE, NJ, World

LABEL = "deploy"  # the algorithm label of the bridge's results
LIVE_ROUTES = ("walker", "hold", "network")
ERROR_BIT = 1  # the motor error bits a failed actuator reports
# s without a new LowCmd_ after which a lockstep bridge off its gantry gives up: time stands still without commands,
# so a runtime that ended or hung would otherwise hold the bridge for ever
LOCKSTEP_LOST = 10.0


class SimBridge:
    """One rollout of ``cfg`` over a :class:`g1fall.robot.dds.Link` (robot side). ``clock``/``sleep``: the
    monotonic clock that paces the physics (a test may hand its own)."""

    def __init__(self, cfg: Config, seed: int, rollout: int, link, clock: Callable[[], float] = time.monotonic,
                 sleep: Callable[[float], None] = time.sleep, say: Callable[[str], None] = print):
        self.cfg, self.link, self.clock, self.sleep, self.say = cfg, link, clock, sleep, say
        self.world = World()
        self.world.apply_shift(cfg.shift)
        rng = np.random.default_rng(cfg.seed(seed, rollout))  # the benchmark's draws, in its order
        self.q0 = DEFAULT_POSE + rng.uniform(-JOINT_NOISE, JOINT_NOISE, NJ)
        self.event_ticks = n_ticks(self.world, PRE_EVENT[cfg.scenario]) + int(
            rng.integers(0, n_ticks(self.world, EVENT_JITTER) + 1))
        self.world.reset(joint_pos=self.q0)
        self.pin = self.world.data.qpos[:7].copy()
        self.stats = {"commands": 0, "bad_crc": 0, "late_steps": 0, "steps": 0}

    def _command(self, last):
        msg, _ = self.link.latest(dds.LOWCMD_TOPIC)
        if msg is None or msg is last[0]:
            return last
        cmd = dds.command_of(msg)
        if not cmd.crc_ok:
            self.stats["bad_crc"] += 1
            return (msg, *last[1:])
        self.stats["commands"] += 1
        on = cmd.enabled.astype(float)
        return msg, cmd.q, cmd.kp * on, cmd.kd * on, (cmd.kd * cmd.dq + cmd.tau) * on

    def run(self, wait: float = 120.0, lockstep: bool = False) -> dict:
        """Play the rollout; returns its window's arrays (the benchmark's) and the bridge's figures.

        Real time (default): a physics step every 5 ms of the clock, a ``LowState_`` after each, the newest command
        applied, as on the robot. ``lockstep``: four physics steps per new ``LowCmd_`` and the state after them, the
        benchmark's tick exactly, whatever this machine's load (the runtime still runs on its own 50 Hz clock)."""
        w = self.world
        dt = w.dt
        window_steps = int(round(self.cfg.window / dt))
        last = (None, DEFAULT_POSE.copy(), np.zeros(NJ), np.zeros(NJ), np.zeros(NJ))  # no command: no torque
        self._gantry, self._walk_step, self._event_step, self._trigger_step = True, -1, -1, -1
        self._rec, self._start_xy, self._speed, self._route = None, None, math.nan, ""
        self._k, self._msg = 0, None
        t0 = self.clock()
        self._publish()
        while self._rec is None or self._rec.t < window_steps:
            if lockstep:
                new = self._command(last)
                waited = self.clock()
                while new[0] is last[0]:  # the state again meanwhile: the runtime sees it fresh (time stands)
                    if self.clock() - t0 > wait and self._gantry:
                        break
                    if not self._gantry and self.clock() - waited > LOCKSTEP_LOST:
                        raise RobotError(f"no LowCmd_ on {dds.LOWCMD_TOPIC} for {LOCKSTEP_LOST:g} s in --lockstep "
                                         f"(the runtime stopped at {self._k * dt:.2f} s of the rollout); accepted: "
                                         "g1fall deploy running until the bridge's window ends")
                    self.sleep(0.0005)
                    if self.clock() - self._published > 0.02:
                        self._publish()
                    new = self._command(last)
                last = new
            else:
                last = self._command(last)
            self._read_route()
            if self._gantry and self.clock() - t0 > wait:
                raise RobotError(f"no runtime took the robot within {wait:g} s (no route 'walker' on "
                                 f"{dds.ROUTE_TOPIC}); accepted: g1fall deploy --arm on the same interface and domain")
            unstable = False
            for _ in range(DECIMATION if lockstep else 1):
                unstable = self._physics_step(last, window_steps)
                if unstable or (self._rec is not None and self._rec.t >= window_steps):
                    break
                if not lockstep:
                    self._publish()
            if unstable:
                break
            if lockstep:
                self._publish()
            else:
                ahead = t0 + self._k * dt - self.clock()
                if ahead > 0:
                    self.sleep(ahead)
                elif ahead < -dt:
                    self.stats["late_steps"] += 1
        arrays = self._rec.finish()
        trig, event = self._trigger_step, self._event_step
        arrays["trigger_time"] = np.array((trig - event) * dt if trig >= 0 else np.nan)
        arrays["unstable"] = np.array(w.unstable())
        wall = self.clock() - t0
        self.stats.update(steps=self._k, realtime_factor=self._k * dt / wall if wall > 0 else math.nan,
                          walk_start_s=self._walk_step * dt, event_s=event * dt, achieved_speed=self._speed,
                          route_at_end=self._route, lockstep=lockstep)
        return {"arrays": arrays, "speed": self._speed, "stats": dict(self.stats)}

    def _read_route(self) -> None:
        route_msg, _ = self.link.latest(dds.ROUTE_TOPIC)
        self._route = route_msg.data if route_msg is not None else ""
        if self._gantry and self._route in LIVE_ROUTES:
            self._gantry, self._walk_step = False, self._k
            self._event_step = self._k + self.event_ticks * DECIMATION
            self.say(f"sim-bridge: the runtime's walker runs; off the gantry; the event comes in "
                     f"{self.event_ticks * DECIMATION * self.world.dt:.2f} s")

    def _physics_step(self, command: tuple, window_steps: int) -> bool:
        """One physics step under ``command``, the event and the recording; True when the simulation diverged."""
        w, d, k = self.world, self.world.data, self._k
        _, target, kp, kd, ff = command
        w.set_feedforward(ff)
        if k == self._event_step - n_ticks(w, 1.0) * DECIMATION:
            self._start_xy = d.qpos[:2].copy()
        if k == self._event_step:
            if self._start_xy is not None:
                self._speed = float(np.linalg.norm(d.qpos[:2] - self._start_xy))  # over the last second
            apply_event(w, self.cfg)
            w.set_feedforward(ff)
            self._rec = Recorder(w, window_steps)
            self.say(f"sim-bridge: event {self.cfg.id}")
        w.step(target, kp, kd)
        if self._gantry:
            d.qpos[:7] = self.pin
            d.qvel[:6] = 0.0
        self._k += 1
        if self._rec is not None:
            self._rec.record()
            if self._trigger_step < 0 and self._route == "network":
                self._trigger_step = k
            return w.unstable()
        return False

    def _publish(self) -> None:
        w, d = self.world, self.world.data
        errors = np.where(w.alive == 0.0, ERROR_BIT, 0)
        self._msg = dds.low_state(d.qpos[3:7], d.qvel[3:6], w.q, w.qd, d.actuator_force, errors, self._k, 0,
                                  self._msg)
        self.link.send_state(self._msg)
        self._published = self.clock()


def save_rollout(out: Path, cfg: Config, rollout: int, played: dict, dt: float) -> dict:
    """Keep one played rollout (``out/rollouts/<config>_<r>.npz`` and its figures) and write the benchmark's
    result files over every rollout of ``cfg`` in ``out``; returns the result (upper means, flags)."""
    folder = out / "rollouts"
    folder.mkdir(parents=True, exist_ok=True)
    stem = f"{cfg.scenario}_{cfg.id}_{rollout}"
    np.savez_compressed(folder / f"{stem}.npz", speed=np.array(played["speed"]), **played["arrays"])
    (folder / f"{stem}.json").write_text(json.dumps(played["stats"], indent=1, default=float))
    lists: dict[str, list] = {}
    speeds = []
    for path in sorted(folder.glob(f"{cfg.scenario}_{cfg.id}_*.npz")):
        with np.load(path, allow_pickle=False) as f:
            for key in f.files:
                if key != "speed":
                    lists.setdefault(key, []).append(f[key])
            speeds.append(float(f["speed"]))
    result = aggregate(lists, speeds, cfg.window, dt)
    save_result(out, cfg, LABEL, result)
    write_summary(out, [cfg], [LABEL])
    return result
