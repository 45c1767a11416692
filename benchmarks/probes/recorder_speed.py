# One-off probe. Finding: preallocated contact buffers cut Recorder.finish from 4.16 to 2.69 ms per window, and dropping mj_rnePostConstraint cut record from 22.3 to 13.7 us per physics step, the arrays bit for bit the same.
"""The metrics Recorder's cost per physics step, this tree's against another commit's, side by side in one run.

One recorded fall (ZTC from a DPC stance, 600 physics steps = one 3 s evaluation window, ~19 contacts per step
once down) is replayed state by state (``set_state`` + ``mj_forward``); per window it times :meth:`Recorder.record`
alone (summed over the steps) and :meth:`Recorder.finish` (the per-window decode), alternating the two
implementations ``--rounds`` times, best and median of the rounds. The machine is noisy: compare within one run.
It also checks which arrays the two give bit for bit, and how far the others differ.

    python benchmarks/probes/recorder_speed.py --old-ref d828f25 [--rounds 7]
"""

from __future__ import annotations

import argparse
import importlib.util
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import mujoco
import numpy as np

from g1fall.bench import metrics
from g1fall.bench.controllers import DPC, ZTC
from g1fall.bench.rollout import tick
from g1fall.sim.robot import World

ROOT = Path(__file__).resolve().parents[2]


def old_recorder(ref: str) -> type:
    """``Recorder`` of ``g1fall/bench/metrics.py`` at git ``ref`` (that file alone, over this tree's imports)."""
    try:
        source = subprocess.run(["git", "-C", str(ROOT), "show", f"{ref}:g1fall/bench/metrics.py"], check=True,
                                capture_output=True, text=True).stdout
    except subprocess.CalledProcessError:
        sys.exit(f"bad --old-ref {ref}: no g1fall/bench/metrics.py there; accepted: a commit of this repository")
    path = Path(tempfile.mkdtemp(prefix="g1fall-recorder-")) / "metrics_old.py"
    path.write_text(source)
    spec = importlib.util.spec_from_file_location("metrics_old", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.Recorder


def recorded_fall(world: World, steps: int = 600) -> list[np.ndarray]:
    world.reset()
    for _ in range(20):
        tick(world, DPC())
    ztc, states = ZTC(), []
    for _ in range(steps):
        world.step(*ztc.act(world))
        states.append(world.get_state())
    return states


def one_window(cls: type, world: World, states: list[np.ndarray]):
    """(seconds in record, seconds in finish, the finished arrays) of one replayed window."""
    rec, spent = cls(world, len(states)), 0.0
    for state in states:
        world.set_state(state)
        mujoco.mj_forward(world.model, world.data)
        t0 = time.perf_counter()
        rec.record()
        spent += time.perf_counter() - t0
    t0 = time.perf_counter()
    arrays = rec.finish()
    return spent, time.perf_counter() - t0, arrays


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--old-ref", required=True, help="the git commit to compare against")
    ap.add_argument("--rounds", type=int, default=7)
    args = ap.parse_args()
    if args.rounds < 1:
        ap.error(f"bad --rounds {args.rounds}; accepted: an integer >= 1")
    world = World()
    states = recorded_fall(world)
    paths = {args.old_ref: old_recorder(args.old_ref), "this tree": metrics.Recorder}
    times: dict[str, list[tuple[float, float]]] = {name: [] for name in paths}
    finished = {}
    for _ in range(args.rounds):
        for name, cls in paths.items():
            rec_s, fin_s, finished[name] = one_window(cls, world, states)
            times[name].append((rec_s, fin_s))
    old, new = finished[args.old_ref], finished["this tree"]
    same = [k for k, a in old.items() if np.array_equal(a, new[k], equal_nan=True)]
    n = len(states)
    print(f"one window of {n} physics steps, {args.rounds} rounds alternating; bit-identical arrays: "
          f"{', '.join(same) or 'none'}")
    for k in (k for k in old if k not in same):
        diff = np.abs(np.asarray(old[k], float) - np.asarray(new[k], float))
        print(f"  {k}: differs, max |difference| {np.nanmax(diff):.3g} (largest value {np.nanmax(np.abs(old[k])):.4g})")
    print()
    print("| path | record, µs per step (best / median) | finish, ms per window (best / median) | both, µs per step (best) |")
    print("|---|---|---|---|")
    for name, ts in times.items():
        rec, fin = sorted(t[0] for t in ts), sorted(t[1] for t in ts)
        mid = len(ts) // 2
        print(f"| {name} | {rec[0] / n * 1e6:.2f} / {rec[mid] / n * 1e6:.2f} | {fin[0] * 1e3:.2f} / {fin[mid] * 1e3:.2f} | "
              f"{(rec[0] + fin[0]) / n * 1e6:.2f} |")


if __name__ == "__main__":
    main()
