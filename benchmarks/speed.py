"""Evaluation speed: raw mj_step/s of the model against evaluation physics steps/s per core.

For each algorithm (the shipped policy as ``ours``), one evaluation window (3 s after a 550 N torso push, walker-held stance
before it) is run with metric collection; its control inputs are recorded and then replayed from the
same initial state with bare ``mj_step`` calls: the "raw" rate is the model's own speed on that very
trajectory, so the ratio is the overhead of our PD law, controller and metric recording.
Then whole configs (pre-event + window, all rollouts) are timed end to end with ``run_config``.

With ``--old-ref REV`` the windows and the paper-size estimate are also timed at git commit REV (its own code,
from a temporary worktree), alternating ``--rounds`` times with this tree's, each figure the best over the
rounds: the machine is noisy (the same measurement varies by up to 2x from one minute to the next), so compare
within one run.

    python benchmarks/speed.py [--repeats 5] [--old-ref 4b77cc9 --rounds 3]
"""

from __future__ import annotations

import argparse
import inspect
import time

import mujoco
import numpy as np
from git_ref import run_at_ref

from g1fall.bench.benchmark import ALGORITHMS, AlgorithmSpec, make_controller, run_config
from g1fall.bench.controllers import BoundSession, LearnedPolicy, Walker
from g1fall.bench.metrics import Recorder
from g1fall.bench.rollout import apply_event, pre_event, tick
from g1fall.bench.scenarios import EVENT_JITTER, PAPER_ROLLOUTS, PRE_EVENT, WALKER, WINDOW, Config, configs
from g1fall.contract import onnx_session
from g1fall.sim.assets import shipped_policy
from g1fall.sim.robot import DECIMATION, World


class _FeedDict:
    """The per-call ``sess.run`` feed (the controllers' path before :class:`BoundSession`), for the side-by-side rows."""

    def __init__(self, bound: BoundSession):
        self.input, self._sess = bound.input, bound.sess
        self._name = self._sess.get_inputs()[0].name

    def run(self) -> np.ndarray:
        return self._sess.run(None, {self._name: self.input})[0]


def feed_dict_controller(name: str, walker: Walker):
    """Baseline or ours running their ONNX network through ``sess.run`` per tick (the old path)."""
    if name == "baseline":
        walker.net = _FeedDict(walker.net)
        return walker
    sess = onnx_session(shipped_policy())
    actuation = LearnedPolicy.from_onnx(shipped_policy()).actuation
    return LearnedPolicy(lambda h: sess.run(None, {"history": h})[0][0].astype(np.float64), actuation)


WINDOW_CONFIG = Config("stance-push", force=550.0, direction=90.0, body="torso")


def start_window(world: World, name: str, r: int, feed_dict: bool = False):
    """The timed window's start: the walker holds the stance until the push (rollout ``r``'s noise), then ``name``
    takes over and the push begins. Returns the controller and the state just before the push (to replay from);
    ``feed_dict``: the old ONNX path."""
    walker = Walker(WALKER)
    pre_event(world, walker, WINDOW_CONFIG, np.random.default_rng(r))
    state = world.get_state()
    if feed_dict:
        ctrl = feed_dict_controller(name, walker)
    else:
        ctrl = walker if name == "baseline" else make_controller(AlgorithmSpec(name), walker)
    if name != "baseline":
        ctrl.reset(world)
    apply_event(world, WINDOW_CONFIG)
    return ctrl, state


def window_rates(world: World, name: str, repeats: int, feed_dict: bool = False) -> tuple[float, float]:
    """(raw mj_step/s, evaluation steps/s) of one window, best of ``repeats``; ``feed_dict``: the old ONNX path."""
    n_ticks = int(round(WINDOW / world.control_dt))
    steps = n_ticks * DECIMATION
    m, d = world.model, world.data
    best_eval, best_raw = 0.0, 0.0
    for r in range(repeats):
        ctrl, state = start_window(world, name, r, feed_dict)
        rec = Recorder(world, steps)
        ctrl_log = np.zeros((steps, m.nu))
        push_log = np.zeros((steps,) + d.xfrc_applied.shape)
        k = 0

        def after_step() -> None:
            nonlocal k
            push_log[k] = d.xfrc_applied  # logging makes the evaluated rate slightly conservative
            ctrl_log[k] = d.ctrl
            rec.record()
            k += 1

        t0 = time.perf_counter()
        for _ in range(n_ticks):
            tick(world, ctrl, after_step)
        rec.finish()
        best_eval = max(best_eval, steps / (time.perf_counter() - t0))
        world.set_state(state)
        t0 = time.perf_counter()
        for k in range(steps):
            d.ctrl[:] = ctrl_log[k]
            d.xfrc_applied[:] = push_log[k]
            mujoco.mj_step(m, d)
        best_raw = max(best_raw, steps / (time.perf_counter() - t0))
    return best_raw, best_eval


def config_rate(world: World, scenario: str, name: str, n_rollouts: int) -> tuple[float, float]:
    """Physics steps/s and seconds per rollout of whole configs (pre-event included), one algorithm."""
    cfgs = configs(scenario)[:: max(1, len(configs(scenario)) // 4)][:4]
    t0 = time.perf_counter()
    steps = 0
    for cfg in cfgs:
        run_config(cfg, [AlgorithmSpec(name)], n_rollouts, seed=0, world=world)
        pre = PRE_EVENT[scenario] + EVENT_JITTER / 2  # mean pre-event time
        steps += n_rollouts * int((pre + WINDOW) / world.dt)
    wall = time.perf_counter() - t0
    return steps / wall, wall / (len(cfgs) * n_rollouts)


def scenario_rollout_seconds(world: World, scenario: str) -> float:
    """Seconds per rollout of all algorithms sharing its pre-event (4 configs of ``scenario`` × 2 rollouts)."""
    algs = [AlgorithmSpec(a) for a in ALGORITHMS]
    cfgs = configs(scenario)[:: max(1, len(configs(scenario)) // 4)][:4]
    t0 = time.perf_counter()
    for cfg in cfgs:
        run_config(cfg, algs, 2, seed=0, world=world)
    return (time.perf_counter() - t0) / (len(cfgs) * 2)


SCENARIOS = ("stance-push", "walk-push", "walk-break")

# what an old tree runs: its own window_rates (benchmarks/speed.py there) and this file's rollout timing on its code
_OLD_SNIPPET = """
import sys, time; sys.path.insert(0, '{{root}}/benchmarks')
from speed import *
{timing}
world = World()
words = [f"{{n}}={{raw:.1f}}/{{ev:.1f}}" for n in ALGORITHMS for raw, ev in [window_rates(world, n, {repeats})]]
words += [f"{{sc}}={{scenario_rollout_seconds(world, sc):.4f}}" for sc in {scenarios!r}]
print(" ".join(words))
"""


def old_rates(ref: str, repeats: int) -> tuple[dict[str, tuple[float, float]], dict[str, float]]:
    """Window rates per algorithm and seconds per rollout per scenario of the tree at git ``ref``."""
    code = _OLD_SNIPPET.format(timing=inspect.getsource(scenario_rollout_seconds), repeats=repeats,
                               scenarios=SCENARIOS)
    windows, rollouts = {}, {}
    for word in run_at_ref(ref, code):
        key, value = word.split("=")
        if "/" in value:
            raw, ev = value.split("/")
            windows[key] = (float(raw), float(ev))
        else:
            rollouts[key] = float(value)
    return windows, rollouts


def paper_hours(per_rollout: dict[str, float]) -> float:
    """Hours on one core of the paper-size benchmark at these seconds per rollout."""
    return sum(len(configs(sc)) * PAPER_ROLLOUTS[sc] * spr for sc, spr in per_rollout.items()) / 3600


def this_rates(world: World, repeats: int) -> tuple[dict[str, tuple[float, float]], dict[str, float]]:
    """:func:`old_rates`' measurements on this tree."""
    return ({n: window_rates(world, n, repeats) for n in ALGORITHMS},
            {sc: scenario_rollout_seconds(world, sc) for sc in SCENARIOS})


def compare(ref: str, world: World, repeats: int, rounds: int) -> None:
    """This tree against git ``ref``, alternating ``rounds`` times (ref first); each figure is the best over the
    rounds (noise only ever adds time)."""
    runs: dict[str, list] = {"old": [], "new": []}
    for r in range(rounds):
        runs["old"].append(old_rates(ref, repeats))
        runs["new"].append(this_rates(world, repeats))
        print(f"  round {r + 1} of {rounds} done", flush=True)
    best = {}
    for side, measured in runs.items():
        windows = {n: (max(m[0][n][0] for m in measured if n in m[0]), max(m[0][n][1] for m in measured if n in m[0]))
                   for n in ALGORITHMS if all(n in m[0] for m in measured)}
        best[side] = windows, {sc: min(m[1][sc] for m in measured) for sc in SCENARIOS}
    (old_w, old_spr), (new_w, new_spr) = best["old"], best["new"]
    print(f"{'algorithm':10s} {'raw/s ' + ref:>16s} {'eval/s':>8s} {'ratio':>6s} {'raw/s now':>10s} {'eval/s':>8s} {'ratio':>6s}")
    for n in ALGORITHMS:
        o = old_w.get(n)
        old_txt = f"{o[0]:16.0f} {o[1]:8.0f} {o[1] / o[0]:6.0%}" if o else f"{'–':>16s} {'–':>8s} {'–':>6s}"
        w = new_w[n]
        print(f"{n:10s} {old_txt} {w[0]:10.0f} {w[1]:8.0f} {w[1] / w[0]:6.0%}")
    print(f"{'scenario':12s} {'s/rollout ' + ref:>20s} {'now':>7s} {'speed-up':>9s}")
    for sc in SCENARIOS:
        print(f"{sc:12s} {old_spr[sc]:20.3f} {new_spr[sc]:7.3f} {old_spr[sc] / new_spr[sc]:8.2f}x")
    print(f"paper size on 2 workers, estimated: {paper_hours(old_spr) / 2 * 60:.1f} min at {ref}, "
          f"{paper_hours(new_spr) / 2 * 60:.1f} min now (x{paper_hours(old_spr) / paper_hours(new_spr):.2f})")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--old-ref", default=None, help="git commit timed beside this tree (windows, paper size)")
    parser.add_argument("--rounds", type=int, default=3, help="alternations of --old-ref and this tree")
    args = parser.parse_args()
    world = World()
    print("== one evaluation window (3 s, 600 physics steps), best of", args.repeats)
    print(f"{'algorithm':10s} {'raw mj_step/s':>14s} {'eval steps/s':>13s} {'ratio':>6s}")
    for name in ALGORITHMS:
        raw, ev = window_rates(world, name, args.repeats)
        print(f"{name:10s} {raw:14.0f} {ev:13.0f} {ev / raw:6.0%}")
        if name in ("baseline", "ours"):  # the same window with the network fed through sess.run per tick
            raw, ev = window_rates(world, name, args.repeats, feed_dict=True)
            print(f"{name + '*':10s} {raw:14.0f} {ev:13.0f} {ev / raw:6.0%}   (* sess.run feed, the old path)")
    print("\n== whole configs with run_config (pre-event walker + window), 4 configs × 2 rollouts, one core")
    print(f"{'scenario':12s} {'algorithm':10s} {'steps/s':>9s} {'s/rollout':>10s}")
    per_rollout = {}
    for scenario in SCENARIOS:
        per_rollout[scenario] = scenario_rollout_seconds(world, scenario)
        for name in ALGORITHMS:
            rate, spr = config_rate(world, scenario, name, 2)
            print(f"{scenario:12s} {name:10s} {rate:9.0f} {spr:10.3f}")
    print(f"\n== paper-size estimate (98 / 98 / 112 rollouts per config; {'+'.join(ALGORITHMS)} sharing the pre-event)")
    for scenario, spr in per_rollout.items():
        n = len(configs(scenario)) * PAPER_ROLLOUTS[scenario]
        print(f"{scenario:12s} {n:6d} rollouts × {spr:.3f} s ({len(ALGORITHMS)} algorithms) = {n * spr / 60:6.1f} min on one core")
    hours = paper_hours(per_rollout)
    print(f"total: {hours:.2f} h on one core, {hours / 2:.2f} h on 2 workers")
    if args.old_ref:
        print(f"\n== this tree against {args.old_ref}, {args.rounds} alternations (each figure the best of them)")
        compare(args.old_ref, world, args.repeats, args.rounds)


if __name__ == "__main__":
    main()
