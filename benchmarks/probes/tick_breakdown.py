# One-off probe. Finding: the ONNX algorithms run at ~50 % of raw mj_step because the network call costs 56 us between physics steps against 34 us back to back (its weights leave the L2 cache); batching would change results in the last bit.
"""Where one evaluation window's time goes, per physics step: the controller's ``act`` (once per 4 steps),
``World.step`` (PD + ``mj_step``), ``Recorder.record`` and ``Recorder.finish``; and the ONNX network call of the
learned policy back to back against between physics steps (the cache effect of ``mj_step`` on its weights).

speed.py's window (``start_window``: a 550 N torso push from a walker-held stance), one core, each figure the best of ``--repeats``
windows. The machine is noisy: compare within one run.

    python benchmarks/probes/tick_breakdown.py [--repeats 3]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import mujoco

from g1fall.bench.metrics import Recorder
from g1fall.bench.scenarios import WINDOW
from g1fall.sim.robot import DECIMATION, World

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # benchmarks/, for speed.py's window
from speed import start_window  # noqa: E402

PARTS = ("act", "step", "record", "finish")


def window_parts(world: World, name: str, repeats: int) -> dict[str, float]:
    """µs per physics step spent in each of PARTS for algorithm ``name``, the best window of ``repeats``."""
    n_ticks = int(round(WINDOW / world.control_dt))
    n = n_ticks * DECIMATION
    clock, best = time.perf_counter, None
    for r in range(repeats):
        ctrl, _ = start_window(world, name, r)
        rec = Recorder(world, n)
        spent = dict.fromkeys(PARTS, 0.0)
        for _ in range(n_ticks):
            t0 = clock()
            command = ctrl.act(world)
            spent["act"] += clock() - t0
            for _ in range(DECIMATION):
                t0 = clock()
                world.step(*command)
                t1 = clock()
                rec.record()
                spent["step"] += t1 - t0
                spent["record"] += clock() - t1
        t0 = clock()
        rec.finish()
        spent["finish"] = clock() - t0
        if best is None or sum(spent.values()) < sum(best.values()):
            best = spent
    return {k: v / n * 1e6 for k, v in best.items()}


def network_call(world: World, calls: int = 500) -> tuple[float, float]:
    """µs per call of the learned policy's network: back to back, and with 4 ``mj_step`` between calls."""
    ours, _ = start_window(world, "ours", 0)
    run, history, clock = ours._run, ours.history, time.perf_counter
    t0 = clock()
    for _ in range(calls):
        run(history)
    hot = (clock() - t0) / calls
    spent = 0.0
    for _ in range(calls):
        for _ in range(DECIMATION):
            mujoco.mj_step(world.model, world.data)
        t0 = clock()
        run(history)
        spent += clock() - t0
    return hot * 1e6, spent / calls * 1e6


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    if args.repeats < 1:
        ap.error(f"bad --repeats {args.repeats}; accepted: an integer >= 1")
    world = World()
    print("| algorithm | " + " | ".join(f"{p}, µs per physics step" for p in PARTS) + " | total |")
    print("|---|" + "---|" * (len(PARTS) + 1))
    for name in ("baseline", "dpc", "crouch", "ours"):
        parts = window_parts(world, name, args.repeats)
        print(f"| {name} | " + " | ".join(f"{parts[p]:.1f}" for p in PARTS) + f" | {sum(parts.values()):.1f} |")
    hot, between = network_call(world)
    print(f"\nours' network: {hot:.1f} µs per call back to back, {between:.1f} µs with {DECIMATION} mj_step between calls")


if __name__ == "__main__":
    main()
