"""One rollout, in the order the benchmark runs it: stand or walk, the event, the recorded window.

:func:`tick` is the one control loop of the project outside the training env: a controller acts once at
50 Hz and its PD command holds for four 200 Hz physics steps. The benchmark, replays and videos, the fall
detector's measurement, the training env's walking starts and the scripts in ``benchmarks/`` all step
the world through it.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from g1fall.bench.controllers import ZTC, Controller, NonFiniteAction, Walker
from g1fall.bench.detector import FallDetector
from g1fall.bench.metrics import Recorder
from g1fall.bench.scenarios import EVENT_JITTER, JOINT_NOISE, PRE_EVENT, WINDOW, Config
from g1fall.contract import HISTORY, actor_obs
from g1fall.sim.robot import DECIMATION, DEFAULT_POSE, NJ, World

Tick = Callable[[int, int], None]  # on_tick(k, ticks): called before tick k of ``ticks``


def tick(world: World, controller: Controller, after_step: Callable[[], None] | None = None) -> None:
    """One 50 Hz control tick: ``controller`` acts once, its PD command holds for DECIMATION physics steps
    (``after_step`` is called after each, e.g. a metrics recorder)."""
    target, kp, kd = controller.act(world)
    for _ in range(DECIMATION):
        world.step(target, kp, kd)
        if after_step is not None:
            after_step()


def n_ticks(world: World, seconds: float) -> int:
    return int(round(seconds / world.control_dt))


def pre_event_holder(cfg: Config, walks_through: bool, by_detector: bool = False) -> str:
    """Who controls the robot before the event: "walker" (walk scenarios; Baseline, whose walker stays in
    control through the event; and every algorithm that waits for the fall detector, which takes over from
    the walker standing as walking, as on a robot that stands with its locomotion policy) or "dpc" (stance
    scenarios with the oracle trigger: the paper's stiff hold, from which the fall controller takes over)."""
    return "walker" if walks_through or by_detector or cfg.scenario.startswith("walk") else "dpc"


def pre_event(
    world: World, holder: Controller, cfg: Config, rng: np.random.Generator, on_tick: Tick | None = None,
) -> tuple[float, np.ndarray]:
    """Stand or walk under ``holder`` until the event.

    Returns the achieved speed over the last second and the last 10 actor observations (with
    a_{t−1} = 0), which a learned policy taking over at the event starts from.
    """
    q0 = DEFAULT_POSE + rng.uniform(-JOINT_NOISE, JOINT_NOISE, NJ)
    world.reset(joint_pos=q0)
    holder.reset(world)
    if isinstance(holder, Walker):
        holder.set_command(cfg.command)
    ticks = n_ticks(world, PRE_EVENT[cfg.scenario]) + int(rng.integers(0, n_ticks(world, EVENT_JITTER) + 1))
    last_second = n_ticks(world, 1.0)
    start_xy = world.data.qpos[:2].copy()
    no_action = np.zeros(NJ)
    history = np.repeat(actor_obs(world, no_action)[None], HISTORY, axis=0)
    for k in range(ticks):
        if k == ticks - last_second:
            start_xy = world.data.qpos[:2].copy()
        if on_tick:
            on_tick(k, ticks)
        tick(world, holder)
        if k >= ticks - HISTORY:
            history[:-1] = history[1:]
            actor_obs(world, no_action, history[-1])
    speed = float(np.linalg.norm(world.data.qpos[:2] - start_xy) / min(1.0, ticks * world.control_dt))
    return speed, history


def apply_event(world: World, cfg: Config) -> None:
    """The config's push or actuator failure, from now."""
    if cfg.is_push:
        if cfg.force > 0:
            world.push(cfg.body, cfg.force, np.deg2rad(cfg.direction), cfg.push_duration, cfg.push_profile)
    else:
        world.break_actuator(cfg.broken)


def record_window(
    world: World, controller: Controller, on_tick: Tick | None = None, window: float = WINDOW,
    holder: Controller | None = None, detector: FallDetector | None = None, history: np.ndarray | None = None,
) -> tuple[dict[str, np.ndarray], bool]:
    """Run the recorded window from the event; returns the metric arrays and an instability flag (the simulation
    diverged, or a learned policy returned a non-finite action: the window ends there either way).

    With a ``detector`` the ``holder`` (walker or DPC) stays in control after the event until the
    detector fires on the pelvis IMU; then ``controller`` takes over (a learned policy with the last 10
    observations). ``trigger_time`` is the firing time after the event (NaN: never; 0: oracle).
    """
    ticks = n_ticks(world, window)
    rec = Recorder(world, ticks * DECIMATION)
    active, trigger_time = controller, 0.0
    if detector is not None:
        active, trigger_time = holder, np.nan
        detector.reset()
        hist = history.copy()
    diverged = False
    for k in range(ticks):
        if on_tick:
            on_tick(k, ticks)
        if active is holder and detector is not None:
            if watch(world, detector, hist):
                trigger_time = k * world.control_dt
                take_over(world, controller, hist)
                active = controller
        try:
            tick(world, active, rec.record)
        except NonFiniteAction:
            diverged = True
            if rec.t == 0:  # the read-outs need a recorded step: one limp tick (the rollout is left out anyway)
                tick(world, ZTC(), rec.record)
            break
        if world.unstable():
            break
    arrays = rec.finish()
    arrays["trigger_time"] = np.array(trigger_time)
    return arrays, diverged or world.unstable()


_NO_ACTION = np.zeros(NJ)


def watch(world: World, detector: FallDetector, history: np.ndarray) -> bool:
    """One tick of the holder's watch: ``history`` (the observations a learned policy would take over with)
    gets this tick's observation with a_{t−1} = 0, and the fall detector reads the pelvis IMU; True when it fires."""
    history[:-1] = history[1:]
    actor_obs(world, _NO_ACTION, history[-1])
    return detector.observe(world)


def take_over(world: World, controller: Controller, history: np.ndarray) -> None:
    """Hand the robot to ``controller``: a learned policy starts from the observations recorded before
    (a_{t−1} = 0), as in training."""
    controller.reset(world)
    if hasattr(controller, "takeover"):
        controller.takeover(history)


def from_event(
    world: World, cfg: Config, controller: Controller, state: np.ndarray, history: np.ndarray,
    takes_over: bool = True, holder: Controller | None = None, detector: FallDetector | None = None,
    on_tick: Tick | None = None, window: float = WINDOW,
) -> tuple[dict[str, np.ndarray], bool]:
    """From the pre-event snapshot ``state``: ``controller`` takes over (unless it kept control through the
    pre-event phase, ``takes_over=False``, or waits for the ``detector``), the event, the recorded window."""
    world.set_state(state)
    world.repair()
    world.clear_push()
    if takes_over and detector is None:
        take_over(world, controller, history)
    apply_event(world, cfg)
    return record_window(world, controller, on_tick, window, holder, detector, history)
