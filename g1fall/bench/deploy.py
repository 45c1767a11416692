"""The deployment loop as on the robot: the walker runs, a fall detector decides, the fall policy takes over.

:func:`measure_detector` gives the detector's figures on the benchmark: detection rate over rollouts that
fall with the walker left running, detection latency after the event, and false alarms over unperturbed
standing and walking and over mild pushes that do not topple the robot.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from g1fall.bench.benchmark import AlgorithmSpec, replay
from g1fall.bench.controllers import Walker
from g1fall.bench.detector import DetectorConfig, FallDetector
from g1fall.bench.rollout import tick
from g1fall.bench.scenarios import SCENARIOS, WALKER, Config, Grid, command_for_speed, configs
from g1fall.sim.robot import DEFAULT_POSE, NJ, World


def _watch(world: World, cfg: Config, seed: int, rollout: int, det: FallDetector) -> dict:
    """One Baseline rollout (walker through the event) with the detector watching from the start."""
    fired = {"pre": False, "tick": None}

    def pre(k: int, n: int) -> None:
        fired["pre"] |= det.observe(world)

    def win(k: int, n: int) -> None:
        if fired["tick"] is None and det.observe(world):
            fired["tick"] = k

    det.reset()
    arrays = replay(cfg, AlgorithmSpec("baseline"), seed, rollout, world, on_pre_tick=pre, on_tick=win)
    latency = np.nan if fired["tick"] is None else fired["tick"] * world.control_dt
    return {"fell": bool(arrays["fell"]), "pre_alarm": fired["pre"], "latency": latency,
            "touch": float(arrays["critical_touch_time"])}


def unperturbed_alarms(world: World, speed: float, seconds: float, det: FallDetector, seed: int = 0) -> int:
    """Detector firings (after re-arming) while the walker stands (speed 0) or walks for ``seconds``."""
    rng = np.random.default_rng(seed)
    walker = Walker(WALKER)
    world.reset(joint_pos=DEFAULT_POSE + rng.uniform(-0.05, 0.05, NJ))
    walker.reset(world)
    walker.set_command(command_for_speed(speed) if speed > 0 else 0.0)
    det.reset()
    alarms, fell = 0, False
    for _ in range(int(seconds / world.control_dt)):
        if det.observe(world):
            alarms += 1
            det.reset()
        tick(world, walker)
        fell |= world.data.xipos[world.pelvis_id, 2] < 0.45
    if fell:
        raise RuntimeError(f"the walker fell during unperturbed {'walking' if speed else 'standing'} at {speed} m/s")
    return alarms


def measure_detector(cfg: DetectorConfig, n_rollouts: int = 2, seed: int = 0, minutes: float = 10.0,
                     progress: Callable[[str], None] | None = None) -> dict:
    """The detector's figures on the three benchmark grids, unperturbed runs and mild pushes."""
    world, det = World(), FallDetector(cfg)
    out: dict = {"config": cfg.__dict__, "grids": {}, "unperturbed": {}, "mild_pushes": {}}
    for scenario in SCENARIOS:
        rows = [_watch(world, c, seed, r, det) for c in configs(scenario) for r in range(n_rollouts)]
        falls = [r for r in rows if r["fell"]]
        lat = np.array([r["latency"] for r in falls])
        margin = np.array([r["touch"] - r["latency"] for r in falls if np.isfinite(r["latency"] + r["touch"])])
        out["grids"][scenario] = {
            "rollouts": len(rows), "falls": len(falls),
            "detected": int(np.isfinite(lat).sum()),
            "detection_rate": float(np.isfinite(lat).mean()) if falls else None,
            "median_latency_s": float(np.nanmedian(lat)) if np.isfinite(lat).any() else None,
            "p90_latency_s": float(np.nanpercentile(lat, 90)) if np.isfinite(lat).any() else None,
            "median_margin_before_touch_s": float(np.median(margin)) if margin.size else None,
            "alarms_without_fall": int(sum(np.isfinite(r["latency"]) for r in rows if not r["fell"])),
            "rollouts_without_fall": len(rows) - len(falls),
            "pre_event_alarms": int(sum(r["pre_alarm"] for r in rows)),
        }
        if progress:
            progress(scenario)
    for speed in (0.0, 0.15, 0.4, 0.75):
        out["unperturbed"][f"{speed:g}"] = {"seconds": minutes * 60,
                                            "alarms": unperturbed_alarms(world, speed, minutes * 60, det, seed)}
        if progress:
            progress(f"unperturbed {speed:g} m/s")
    mild_grid = Grid(forces=(150.0,), push_duration=0.1, push_profile="constant")  # whatever the benchmark default
    mild = configs("walk-push", mild_grid) + configs("stance-push", mild_grid)
    rows = [_watch(world, c, seed, r, det) for c in mild for r in range(n_rollouts)]
    standing = [r for r in rows if not r["fell"]]
    out["mild_pushes"] = {"pushes": "150 N for 0.1 s, 8 directions x head/torso/pelvis, standing and 3 speeds",
                          "rollouts": len(rows), "not_toppled": len(standing),
                          "false_alarms": int(sum(np.isfinite(r["latency"]) or r["pre_alarm"] for r in standing))}
    return out
