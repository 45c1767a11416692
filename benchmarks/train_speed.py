"""Training throughput on this machine, in one run:

1. raw ``mj_step``/s of the G1 model (a limp fall from standing), and the 50 Hz physics ceiling (÷ 4);
2. ``G1Fall-v0`` env steps/s in one process with random actions (rewards, privileged vector, history on);
3. PPO end-to-end env steps/s (FallPPO + ROA + LCP, VecNormalize) for DummyVecEnv(4) and for our
   GroupedSubprocVecEnv (4 envs in 2 processes) and SB3's SubprocVecEnv(4).

    python benchmarks/train_speed.py [--steps 16384]
"""

from __future__ import annotations

import argparse
import time

import mujoco
import numpy as np
import torch
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecNormalize

from g1fall import config as config_mod
from g1fall.env import EnvConfig, G1FallEnv
from g1fall.robot import World
from g1fall.train import NORM_KEYS, _make_env, env_config, make_model
from g1fall.vec_env import GroupedSubprocVecEnv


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


def env_rate(n_steps: int) -> float:
    env = G1FallEnv(EnvConfig(), seed=0)
    rng = np.random.default_rng(0)
    env.reset(seed=0)
    t0 = time.perf_counter()
    for _ in range(n_steps):
        _, _, term, trunc, _ = env.step(rng.uniform(-1, 1, 29).astype(np.float32))
        if term or trunc:
            env.reset()
    return n_steps / (time.perf_counter() - t0)


def ppo_rate(kind: str, cfg: dict, n_steps: int) -> float:
    fns = [_make_env(env_config(cfg), i) for i in range(4)]
    venv = {"dummy": lambda: DummyVecEnv(fns), "grouped": lambda: GroupedSubprocVecEnv(fns, n_workers=2),
            "subproc": lambda: SubprocVecEnv(fns, start_method="forkserver")}[kind]()
    venv = VecNormalize(venv, norm_obs_keys=NORM_KEYS)
    model = make_model(cfg, venv, seed=0)
    model.learn(cfg["ppo"]["n_steps"] * 4)  # warm-up: process start, walker bank, first update
    t0 = time.perf_counter()
    model.learn(n_steps, reset_num_timesteps=False)
    rate = n_steps / (time.perf_counter() - t0)
    venv.close()
    return rate


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=16384, help="env steps timed per PPO configuration")
    args = parser.parse_args()
    torch.set_num_threads(1)
    cfg = config_mod.load()
    cfg["ppo"] = {**cfg["ppo"], "n_steps": 1024, "batch_size": 1024}
    raw = raw_mj_step()
    print(f"raw mj_step/s: {raw:,.0f}  -> 50 Hz physics ceiling {raw / 4:,.0f} policy steps/s")
    rate = env_rate(5000)
    print(f"G1Fall-v0, one process, random actions: {rate:,.0f} env steps/s ({rate / (raw / 4):.0%} of the ceiling)")
    for kind in ("dummy", "grouped", "subproc"):
        label = {"dummy": "DummyVecEnv(4)", "grouped": "GroupedSubprocVecEnv(4 envs, 2 procs)",
                 "subproc": "SB3 SubprocVecEnv(4)"}[kind]
        print(f"PPO end to end, {label}: {ppo_rate(kind, cfg, args.steps):,.0f} env steps/s")


if __name__ == "__main__":
    main()
