"""Training throughput on this machine, every path side by side in one run:

1. raw ``mj_step``/s of the G1 model (a limp fall from standing) in 1 process and in N processes at once:
   the 50 Hz physics ceiling (÷ 4 physics steps per policy step);
2. ``G1Fall-v0`` env steps/s in one process with random actions (rewards, privileged vector, history on),
   for this tree and, with ``--old-ref``, for another git commit (run from a temporary worktree);
3. vec envs alone (random actions, no learner): DummyVecEnv, SB3's SubprocVecEnv and our
   SharedMemoryVecEnv at n_envs 4 / 8 / 16;
4. the learner alone: one ``FallPPO.train()`` on a fixed 4096-sample rollout, LCP on the whole minibatch or a
   subsample, 1 or all torch threads, and the LCP penalty's value either way;
5. PPO end to end (FallPPO + ROA + LCP + VecNormalize + curriculum), the old default (DummyVecEnv(4),
   n_steps 1024, full LCP, 1 thread) beside the new one (hyperparams/ppo.yml) and the steps between;
6. where the default path's time goes (``breakdown``): the main process's seconds per vec step in its own env
   slice, waiting for the workers, the policy's forward, VecNormalize, the rest of SB3's collection loop and the
   update, with each core's busy share; and MuJoCo's own timers for the training env's ``mj_step`` (collision,
   constraint solver, ...) beside ``mj_rnePostConstraint``, which the env calls after every physics step.

    python benchmarks/train_speed.py [--steps 16384] [--old-ref 97d7f3b] [--skip vec,learner]
    python benchmarks/train_speed.py --skip raw,env,vec,learner,ppo        # the breakdown alone

Every PPO configuration collects 4096 samples per update (n_envs × n_steps), so they optimise the same thing.
"""

from __future__ import annotations

import argparse
import copy
import inspect
import multiprocessing as mp
import os
import time
from dataclasses import replace

import mujoco
import numpy as np
import torch
from git_ref import run_at_ref
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecNormalize

from g1fall.learn import config as config_mod
from g1fall.learn.config import TrainConfig
from g1fall.learn.env import G1FallEnv
from g1fall.learn.train import NORM_KEYS, _make_env, make_model
from g1fall.learn.vec_env import SharedMemoryVecEnv
from g1fall.sim.robot import World

SAMPLES_PER_UPDATE = 4096

# what an old tree runs to measure its env (the same loop as env_rate below, on that tree's code)
_OLD_ENV_SNIPPET = """
import sys, time, numpy as np
sys.path.insert(0, {root!r})
try:  # the layered layout (g1fall/sim, bench, learn)
    from g1fall.learn import config as C
    from g1fall.learn.env import G1FallEnv, WalkerBank
    from g1fall.sim import robot
    env_config = lambda cfg: cfg.env_config()
except ImportError:  # an old tree's flat layout
    from g1fall import config as C
    from g1fall import robot
    from g1fall.env import G1FallEnv, WalkerBank
    from g1fall.train import env_config
env = G1FallEnv(env_config(C.load({hyper!r})), seed=0)
if getattr(env, "_bank", 0) is None:  # trees that record the walker bank at the first walking reset: not timed
    env._bank = WalkerBank(env.world, env.cfg.walker_bank_seconds, np.random.default_rng(0))
rng = np.random.default_rng(0)
actions = rng.uniform(-1, 1, ({n}, 29)).astype(np.float32)
for a in actions[:500]:
    if any(env.step(a)[2:4]): env.reset()
{timer}
t0 = time.perf_counter()
for a in actions:
    if any(env.step(a)[2:4]): env.reset()
print({n} / (time.perf_counter() - t0), watch.seconds["mj_step"])
"""


class Stopwatch:
    """Adds up the seconds spent in named functions of modules or classes while active (main process only: the
    vec env's workers import their own, unwrapped copies). Self-contained: ``old_env_rate`` hands its source to
    an old tree's interpreter."""

    def __init__(self) -> None:
        self.seconds: dict[str, float] = {}
        self.calls: dict[str, int] = {}
        self._saved: list[tuple[object, str, object]] = []

    def wrap(self, owner: object, name: str, label: str) -> None:
        inner = getattr(owner, name)
        self.seconds[label], self.calls[label] = 0.0, 0

        def timed(*args, **kwargs):
            t0 = time.perf_counter()
            try:
                return inner(*args, **kwargs)
            finally:
                self.seconds[label] += time.perf_counter() - t0
                self.calls[label] += 1

        self._saved.append((owner, name, inner))
        setattr(owner, name, timed)

    def restore(self) -> None:
        for owner, name, inner in reversed(self._saved):
            setattr(owner, name, inner)
        self._saved.clear()


# ---------------------------------------------------------------------------- physics and env
def raw_mj_step(seconds: float = 3.0, repeats: int = 3) -> float:
    world = World()
    m, d = world.model, world.data
    best = 0.0
    for _ in range(repeats):
        world.reset()
        n = int(seconds / world.dt)
        t0 = time.perf_counter()
        for _ in range(n):
            mujoco.mj_step(m, d)
        best = max(best, n / (time.perf_counter() - t0))
    return best


def _raw_worker(queue) -> None:
    queue.put(raw_mj_step())


def raw_mj_step_parallel(n_procs: int) -> float:
    """Sum of raw mj_step/s of ``n_procs`` processes stepping at the same time."""
    ctx = mp.get_context("forkserver")
    queue = ctx.Queue()
    procs = [ctx.Process(target=_raw_worker, args=(queue,)) for _ in range(n_procs)]
    for p in procs:
        p.start()
    rates = [queue.get() for _ in procs]
    for p in procs:
        p.join()
    return float(sum(rates))


def env_rate(cfg: TrainConfig, n_steps: int = 3000) -> tuple[float, float]:
    """(env steps/s, seconds inside mj_step) over ``n_steps`` random-action steps after a warm-up."""
    from g1fall.sim import robot

    env = G1FallEnv(cfg.env_config(), seed=0)
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1, 1, (n_steps, 29)).astype(np.float32)
    for a in actions[:500]:
        if any(env.step(a)[2:4]):
            env.reset()
    watch = Stopwatch()
    watch.wrap(robot.mujoco, "mj_step", "mj_step")  # World.step calls it through the module
    try:
        t0 = time.perf_counter()
        for a in actions:
            if any(env.step(a)[2:4]):
                env.reset()
        wall = time.perf_counter() - t0
    finally:
        watch.restore()
    return n_steps / wall, watch.seconds["mj_step"]


def old_env_rate(ref: str, n_steps: int = 3000) -> tuple[float, float]:
    """:func:`env_rate` of the tree at git ``ref`` (its own env and hyperparams/ppo.yml), in a subprocess."""
    timer = inspect.getsource(Stopwatch) + "watch = Stopwatch()\nwatch.wrap(robot.mujoco, 'mj_step', 'mj_step')"
    code = _OLD_ENV_SNIPPET.format(root="{root}", hyper="{root}/hyperparams/ppo.yml", n=n_steps, timer=timer)
    rate, seconds = run_at_ref(ref, code)
    return float(rate), float(seconds)


def old_ppo_rate(ref: str, n_steps: int) -> float:
    """PPO end to end of the tree at git ``ref`` with its own default (its hyperparams/ppo.yml: DummyVecEnv(4) before
    the shared-memory vec env, that env since), timed by that tree's own benchmarks/train_speed.py (whose
    ``ppo_rate`` took the vec env's kind first until the config held it)."""
    code = ("import inspect, sys, torch; sys.path.insert(0, '{root}/benchmarks'); torch.set_num_threads(1)\n"
            "import train_speed as T\n"
            "try:\n    from g1fall.learn import config as C\nexcept ImportError:\n    from g1fall import config as C\n"
            "if __name__ == '__main__':\n"
            "    cfg = C.load('{root}/hyperparams/ppo.yml')\n"
            "    old = next(iter(inspect.signature(T.ppo_rate).parameters)) == 'kind'\n"
            f"    print(T.ppo_rate('dummy', cfg, {n_steps}) if old else T.ppo_rate(cfg, {n_steps}))\n")
    return float(run_at_ref(ref, code)[0])


# ---------------------------------------------------------------------------- vec envs
def make_venv(kind: str, cfg: TrainConfig, n_envs: int, main_share: float = 1.0):
    fns = [_make_env(cfg.env_config(), i) for i in range(n_envs)]
    if kind == "dummy":
        return DummyVecEnv(fns)
    if kind == "subproc":
        return SubprocVecEnv(fns, start_method="forkserver")
    return SharedMemoryVecEnv(fns, main_share=main_share)


def vec_rate(kind: str, cfg: TrainConfig, n_envs: int, n_steps: int, main_share: float = 1.0) -> float:
    venv = make_venv(kind, cfg, n_envs, main_share)
    rng = np.random.default_rng(0)
    venv.reset()
    steps = max(20, n_steps // n_envs)
    for _ in range(20):
        venv.step(rng.uniform(-1, 1, (n_envs, 29)).astype(np.float32))
    t0 = time.perf_counter()
    for _ in range(steps):
        venv.step(rng.uniform(-1, 1, (n_envs, 29)).astype(np.float32))
    rate = steps * n_envs / (time.perf_counter() - t0)
    venv.close()
    return rate


# ---------------------------------------------------------------------------- learner
def learner_times(cfg: TrainConfig, variants: list[tuple[float, int]], repeats: int = 2) -> list[tuple[float, float]]:
    """(seconds per train() call, mean LCP penalty) per (lcp_subsample, threads), on one fixed rollout."""
    c = replace(cfg, ppo=replace(cfg.ppo, n_steps=SAMPLES_PER_UPDATE // 4, target_kl=None))  # no early stop: same work
    venv = VecNormalize(DummyVecEnv([_make_env(c.env_config(), i) for i in range(4)]), norm_obs_keys=NORM_KEYS)
    model = make_model(c, venv, seed=0)
    model.learn(SAMPLES_PER_UPDATE)  # fills the rollout buffer (and runs one update)
    state = copy.deepcopy(model.policy.state_dict())
    opt_state = copy.deepcopy(model.policy.optimizer.state_dict())
    results = []
    for subsample, threads in variants:
        model.lcp_subsample, model.train_threads = subsample, threads
        best, penalty = np.inf, 0.0
        for _ in range(repeats):
            model.policy.load_state_dict(state)
            model.policy.optimizer.load_state_dict(opt_state)
            t0 = time.perf_counter()
            model.train()
            best = min(best, time.perf_counter() - t0)
            penalty = model.logger.name_to_value.get("train/lcp_penalty", np.nan)
        results.append((best, float(penalty)))
    venv.close()
    return results


def warm_model(cfg: TrainConfig, main_share: float = 1.0, held: bool = False):
    """(venv, model) on ``cfg``'s path after one warm-up update (processes, walker banks, the first update);
    ``held``: the hold action's mean set to 1 (std 0.5), as runs 15-17 started, so that most episodes stay in DPC's
    stiff hold (runs 15-17 logged slower windows; this times the path itself)."""
    venv = VecNormalize(make_venv(cfg.vec_env, cfg, cfg.n_envs, main_share), norm_obs_keys=NORM_KEYS)
    model = make_model(cfg, venv, seed=0)
    if held:
        with torch.no_grad():
            model.policy.action_net.weight[-1] = 0.0
            model.policy.action_net.bias[-1] = 1.0
            model.policy.log_std[-1] = -0.7
    model.learn(SAMPLES_PER_UPDATE)
    return venv, model


def ppo_rate(cfg: TrainConfig, n_steps: int, main_share: float = 1.0, held: bool = False) -> float:
    """PPO end to end on ``cfg``: env steps/s over ``n_steps`` after the warm-up (:func:`warm_model`)."""
    venv, model = warm_model(cfg, main_share, held)
    t0 = time.perf_counter()
    model.learn(n_steps, reset_num_timesteps=False)
    rate = n_steps / (time.perf_counter() - t0)
    venv.close()
    return rate


def ppo_breakdown(cfg: TrainConfig, n_steps: int) -> tuple[float, dict[str, float]]:
    """(wall seconds, seconds per part) of ``n_steps`` PPO steps on ``cfg``'s path (the shared-memory vec env),
    after a warm-up update. Parts are exclusive: a parent's figure excludes its children's."""
    from stable_baselines3.common.on_policy_algorithm import OnPolicyAlgorithm

    from g1fall.learn import algo, policy, vec_env

    venv, model = warm_model(cfg)
    watch = Stopwatch()
    watch.wrap(vec_env, "_step_slice", "main process's env slice")
    watch.wrap(vec_env, "_acquire", "waiting for the workers")
    watch.wrap(policy.ROAPolicy, "forward", "policy forward")
    watch.wrap(VecNormalize, "step_wait", "vec env step + VecNormalize")
    watch.wrap(OnPolicyAlgorithm, "collect_rollouts", "collection")
    watch.wrap(algo.FallPPO, "train", "update (all cores)")
    try:
        t0 = time.perf_counter()
        model.learn(n_steps, reset_num_timesteps=False)
        wall = time.perf_counter() - t0
    finally:
        watch.restore()
        venv.close()
    t = watch.seconds
    step = t["vec env step + VecNormalize"]
    parts = {
        "main process's env slice": t["main process's env slice"],
        "waiting for the workers": t["waiting for the workers"],
        "VecNormalize and the vec env's own overhead": step - t["main process's env slice"] - t["waiting for the workers"],
        "policy forward": t["policy forward"],
        "rest of SB3's collection loop": t["collection"] - step - t["policy forward"],
        "update (all cores)": t["update (all cores)"],
    }
    parts["outside collection and update"] = wall - t["collection"] - t["update (all cores)"]
    return wall, parts


MJ_TIMERS = ("POS_KINEMATICS", "POS_INERTIA", "COL_BROAD", "COL_NARROW", "POS_MAKE", "POS_PROJECT", "VELOCITY",
             "ACTUATION", "CONSTRAINT")


def mj_step_breakdown(cfg: TrainConfig, n_steps: int = 2000) -> tuple[float, dict[str, float], float]:
    """MuJoCo's timers over ``n_steps`` random-action steps of the training env: (µs per ``mj_step``, µs per
    stage, µs per ``mj_rnePostConstraint``, which the env calls after each physics step)."""
    env = G1FallEnv(cfg.env_config(), seed=0)
    env.set_progress(1.0)
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1, 1, (n_steps, env.action_space.shape[0])).astype(np.float32)
    for a in actions[:300]:
        if any(env.step(a)[2:4]):
            env.reset()
    d = env.world.data
    ids = [mujoco.mjtTimer.mjTIMER_STEP] + [getattr(mujoco.mjtTimer, f"mjTIMER_{n}") for n in MJ_TIMERS]
    total = np.zeros(len(ids))  # seconds per timer, summed over episodes: every reset zeroes MuJoCo's timers
    count = 0

    def harvest() -> None:
        nonlocal count
        total[:] += [d.timer[i].duration for i in ids]
        count += d.timer[ids[0]].number

    watch = Stopwatch()
    watch.wrap(mujoco, "mj_rnePostConstraint", "rne")  # the env calls it through the module
    try:
        for t in d.timer:
            t.duration, t.number = 0.0, 0
        for a in actions:
            if any(env.step(a)[2:4]):
                harvest()
                env.reset()
                for t in d.timer:  # the reset's own mj_forward is not a step's
                    t.duration, t.number = 0.0, 0
        harvest()
    finally:
        watch.restore()
    us = 1e6 * total / max(count, 1)  # µs per mj_step
    stages = {name.lower(): float(v) for name, v in zip(MJ_TIMERS, us[1:])}
    return float(us[0]), stages, 1e6 * watch.seconds["rne"] / max(watch.calls["rne"], 1)


def variant(cfg: TrainConfig, vec_env: str, n_envs: int, subsample: float, threads: int) -> TrainConfig:
    return replace(cfg, vec_env=vec_env, n_envs=n_envs, ppo=replace(cfg.ppo, n_steps=SAMPLES_PER_UPDATE // n_envs),
                   lcp=replace(cfg.lcp, subsample=subsample), train=replace(cfg.train, learner_threads=threads))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=16384, help="env steps timed per PPO configuration")
    parser.add_argument("--old-ref", default=None, help="git commit whose env is timed beside this tree's")
    parser.add_argument("--skip", default="",
                        help="comma list of parts to skip: raw, env, vec, learner, ppo, breakdown")
    args = parser.parse_args()
    skip = set(filter(None, args.skip.split(",")))
    parts = ("raw", "env", "vec", "learner", "ppo", "breakdown")
    if skip - set(parts) or args.steps < 1:
        parser.exit(2, f"error: bad --skip {args.skip!r} / --steps {args.steps}; accepted: --skip a comma list of "
                       f"{', '.join(parts)}, --steps >= 1\n")
    torch.set_num_threads(1)
    cores = os.cpu_count() or 1
    cfg = config_mod.load()
    new_sub = cfg.lcp.subsample
    new_threads = cfg.train.learner_threads or cores

    raw = raw_mj_step()
    print(f"raw mj_step/s, 1 process: {raw:,.0f} -> 50 Hz ceiling {raw / 4:,.0f} policy steps/s")
    if "raw" not in skip and cores > 1:
        par = raw_mj_step_parallel(cores)
        print(f"raw mj_step/s, {cores} processes at once: {par:,.0f} -> ceiling {par / 4:,.0f} policy steps/s")
    if "env" not in skip:
        n = 3000
        rate, in_step = env_rate(cfg, n)
        print(f"G1Fall-v0, one process, random actions: {rate:,.0f} env steps/s; mj_step {in_step / (n / rate):.0%} "
              f"of the time; Python around it {1e6 * (n / rate - in_step) / n:.0f} µs per env step")
        if args.old_ref:
            old, old_in = old_env_rate(args.old_ref, n)
            print(f"G1Fall-v0 at {args.old_ref}: {old:,.0f} env steps/s; mj_step {old_in / (n / old):.0%} of the time; "
                  f"Python around it {1e6 * (n / old - old_in) / n:.0f} µs per env step -> this tree x{rate / old:.2f}")
    if "vec" not in skip:
        for n in (4, 8, 16):
            rates = {kind: vec_rate(kind, cfg, n, 8192) for kind in ("dummy", "subproc", "shared")}
            half = vec_rate("shared", cfg, n, 8192, main_share=0.5)
            print(f"vec env alone, n_envs {n:2d}: DummyVecEnv {rates['dummy']:,.0f}, SubprocVecEnv "
                  f"{rates['subproc']:,.0f}, SharedMemoryVecEnv {rates['shared']:,.0f} (main process steps half a "
                  f"share: {half:,.0f}) env steps/s")
    if "learner" not in skip:
        subs = sorted({1.0, 0.5, 0.25, new_sub}, reverse=True)
        variants = [(sub, threads) for sub in subs for threads in sorted({1, cores})]
        times = learner_times(cfg, variants)
        for (sub, threads), (sec, gp) in zip(variants, times):
            print(f"learner, one update of {SAMPLES_PER_UPDATE} samples (5 epochs), LCP subsample {sub:g}, "
                  f"{threads} thread(s): {sec:.2f} s (x{times[0][0] / sec:.2f}); LCP penalty {gp:.4g}")
    if "ppo" not in skip:
        n_new = cfg.n_envs
        runs = [
            ("old default: DummyVecEnv(4), full LCP, 1 thread", variant(cfg, "dummy", 4, 1.0, 1)),
            ("DummyVecEnv(4), new learner", variant(cfg, "dummy", 4, new_sub, new_threads)),
            ("SharedMemoryVecEnv(4), new learner", variant(cfg, "shared", 4, new_sub, new_threads)),
            ("SharedMemoryVecEnv(8), new learner", variant(cfg, "shared", 8, new_sub, new_threads)),
            (f"new default: SharedMemoryVecEnv({n_new}), new learner",
             variant(cfg, "shared", n_new, new_sub, new_threads)),
        ]
        if n_new != 16:
            runs.append(("SharedMemoryVecEnv(16), new learner", variant(cfg, "shared", 16, new_sub, new_threads)))
        runs.append(("SharedMemoryVecEnv(16), main process steps half a share",
                     variant(cfg, "shared", 16, new_sub, new_threads)))
        runs.append(("new default with LCP on a quarter of each minibatch", variant(cfg, "shared", n_new, 0.25, new_threads)))
        runs.append(("new default with the hold action (env.leg_gain_max 1), held", replace(
            cfg, env=replace(cfg.env, leg_gain_max=1.0))))
        base = None
        if args.old_ref:
            base = old_ppo_rate(args.old_ref, args.steps)
            print(f"PPO end to end at {args.old_ref} (its default recipe, vec env and env): {base:,.0f} env steps/s (x1.00)")
        for label, c in runs:
            rate = ppo_rate(c, args.steps, main_share=0.5 if "half a share" in label else 1.0, held="held" in label)
            base = base or rate
            print(f"PPO end to end, {label}: {rate:,.0f} env steps/s (x{rate / base:.2f})")
    if "breakdown" not in skip:
        wall, parts = ppo_breakdown(cfg, args.steps)
        vec_steps = args.steps / cfg.n_envs
        print(f"where the default path's time goes ({args.steps} env steps, {args.steps / wall:,.0f} env steps/s; "
              f"main process, ms per vec step of {cfg.n_envs} envs):")
        for label, sec in parts.items():
            print(f"  {label:45s} {1e3 * sec / vec_steps:6.2f} ms  {sec / wall:6.1%}")
        # the main process is busy but for its wait; the workers step while the main process steps its slice
        # and while it waits, and idle through everything else but the update, which uses every core
        busy_workers = parts["main process's env slice"] + parts["waiting for the workers"]
        print(f"  busy: the main process's core {1 - parts['waiting for the workers'] / wall:.0%} of the wall time, "
              f"the other core at most {(busy_workers + parts['update (all cores)']) / wall:.0%} (its worker's slice, "
              "then the update's second thread)")
        per_step, stages, rne = mj_step_breakdown(cfg)
        print(f"mj_step in the training env (MuJoCo's timers, random actions, p = 1): {per_step:.1f} µs; "
              + ", ".join(f"{k} {v:.1f}" for k, v in stages.items())
              + f"; mj_rnePostConstraint after it: {rne:.1f} µs")


if __name__ == "__main__":
    main()
