"""A SubprocVecEnv that runs several envs per worker process.

SB3's SubprocVecEnv puts one env in each process and pays one pipe round trip per env and step
(~0.2 ms here, against ~0.3 ms of G1 physics). On 2 cores that makes 4 subprocess envs barely faster
than 4 envs in one process. Here each of ``n_workers`` processes steps a group of envs and answers with
one message of stacked arrays, so the pipe cost is paid once per worker and step.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import time
from collections.abc import Callable, Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.vec_env.base_vec_env import CloudpickleWrapper, VecEnvIndices
from stable_baselines3.common.vec_env.subproc_vec_env import SubprocVecEnv, _stack_obs

SPIN_SECONDS = 0.002


def _group_worker(remote, parent_remote, fns_wrapper: CloudpickleWrapper) -> None:
    from stable_baselines3.common.env_util import is_wrapped

    parent_remote.close()
    envs: list[gym.Env] = [fn() for fn in fns_wrapper.var]
    space = envs[0].observation_space
    while True:
        try:
            # spin briefly before blocking: waking a sleeping process costs ~0.5 ms on small VMs, more than
            # the main process needs to compute the next actions
            deadline = time.perf_counter() + SPIN_SECONDS
            while not remote.poll(0) and time.perf_counter() < deadline:
                pass
            cmd, data = remote.recv()
        except (EOFError, KeyboardInterrupt):
            break
        if cmd == "step":
            obs, rews, dones, infos, reset_infos = [], [], [], [], []
            for env, action in zip(envs, data):
                ob, rew, terminated, truncated, info = env.step(action)
                done = terminated or truncated
                info["TimeLimit.truncated"] = truncated and not terminated
                reset_info: dict = {}
                if done:
                    info["terminal_observation"] = ob
                    ob, reset_info = env.reset()
                obs.append(ob), rews.append(rew), dones.append(done), infos.append(info)
                reset_infos.append(reset_info)
            remote.send((_stack_obs(obs, space), np.array(rews), np.array(dones), infos, reset_infos))
        elif cmd == "reset":
            results = [env.reset(seed=seed, **({"options": opt} if opt else {})) for env, (seed, opt) in zip(envs, data)]
            remote.send((_stack_obs([r[0] for r in results], space), [r[1] for r in results]))
        elif cmd == "env_method":
            idx, name, args, kwargs = data
            remote.send([envs[i].get_wrapper_attr(name)(*args, **kwargs) for i in idx])
        elif cmd == "get_attr":
            idx, name = data
            remote.send([envs[i].get_wrapper_attr(name) for i in idx])
        elif cmd == "has_attr":
            remote.send(all(hasattr(env.unwrapped, data) or hasattr(env, data) for env in envs))
        elif cmd == "set_attr":
            idx, name, value = data
            remote.send([setattr(envs[i], name, value) for i in idx])
        elif cmd == "is_wrapped":
            idx, cls = data
            remote.send([is_wrapped(envs[i], cls) for i in idx])
        elif cmd == "get_spaces":
            remote.send((envs[0].observation_space, envs[0].action_space))
        elif cmd == "close":
            for env in envs:
                env.close()
            remote.close()
            break


class GroupedSubprocVecEnv(SubprocVecEnv):
    """``len(env_fns)`` envs in ``n_workers`` processes (default: one per core, at most one per env)."""

    def __init__(self, env_fns: list[Callable[[], gym.Env]], n_workers: int | None = None, start_method: str | None = None):
        self.waiting = False
        self.closed = False
        n_envs = len(env_fns)
        n_workers = max(1, min(n_workers or os.cpu_count() or 1, n_envs))
        groups = [list(g) for g in np.array_split(np.arange(n_envs), n_workers)]
        self.groups = groups
        self.where = [(w, j) for w, g in enumerate(groups) for j in range(len(g))]  # env index -> (worker, local)
        # forkserver: children fork from a clean server; measured here, envs in spawned children step
        # 1.4x slower than in the main process, in forked / forkserver children as fast
        start_method = start_method or ("forkserver" if "forkserver" in mp.get_all_start_methods() else "spawn")
        ctx = mp.get_context(start_method)
        self.remotes, self.work_remotes = zip(*[ctx.Pipe() for _ in range(n_workers)])
        self.processes = []
        for work_remote, remote, group in zip(self.work_remotes, self.remotes, groups):
            fns = CloudpickleWrapper([env_fns[i] for i in group])
            process = ctx.Process(target=_group_worker, args=(work_remote, remote, fns), daemon=True)
            process.start()
            self.processes.append(process)
            work_remote.close()
        self.remotes[0].send(("get_spaces", None))
        observation_space, action_space = self.remotes[0].recv()
        super(SubprocVecEnv, self).__init__(n_envs, observation_space, action_space)

    # ------------------------------------------------------------------ stepping
    def step_async(self, actions: np.ndarray) -> None:
        for remote, group in zip(self.remotes, self.groups):
            remote.send(("step", actions[group[0] : group[-1] + 1]))
        self.waiting = True

    def step_wait(self):
        results = [remote.recv() for remote in self.remotes]
        self.waiting = False
        obs = {k: np.concatenate([r[0][k] for r in results]) for k in results[0][0]} if isinstance(
            results[0][0], dict) else np.concatenate([r[0] for r in results])
        rews = np.concatenate([r[1] for r in results]).astype(np.float32)  # as DummyVecEnv
        dones = np.concatenate([r[2] for r in results])
        infos = [i for r in results for i in r[3]]
        self.reset_infos = [i for r in results for i in r[4]]
        return obs, rews, dones, infos

    def reset(self):
        for remote, group in zip(self.remotes, self.groups):
            remote.send(("reset", [(self._seeds[i], self._options[i]) for i in group]))
        results = [remote.recv() for remote in self.remotes]
        self._reset_seeds()
        self._reset_options()
        self.reset_infos = [i for r in results for i in r[1]]
        if isinstance(results[0][0], dict):
            return {k: np.concatenate([r[0][k] for r in results]) for k in results[0][0]}
        return np.concatenate([r[0] for r in results])

    # ------------------------------------------------------------------ attributes and methods
    def _by_worker(self, indices: VecEnvIndices) -> list[tuple[int, list[int]]]:
        per: dict[int, list[int]] = {}
        for i in self._get_indices(indices):
            w, j = self.where[i]
            per.setdefault(w, []).append(j)
        return sorted(per.items())

    def _call(self, cmd: str, indices: VecEnvIndices, *payload: Any) -> list[Any]:
        targets = self._by_worker(indices)
        for w, local in targets:
            self.remotes[w].send((cmd, (local, *payload)))
        return [x for w, _ in targets for x in self.remotes[w].recv()]

    def env_method(self, method_name: str, *method_args, indices: VecEnvIndices = None, **method_kwargs) -> list[Any]:
        return self._call("env_method", indices, method_name, method_args, method_kwargs)

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        return self._call("get_attr", indices, attr_name)

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        self._call("set_attr", indices, attr_name, value)

    def env_is_wrapped(self, wrapper_class: type[gym.Wrapper], indices: VecEnvIndices = None) -> list[bool]:
        return self._call("is_wrapped", indices, wrapper_class)

    def has_attr(self, attr_name: str) -> bool:
        for remote in self.remotes:
            remote.send(("has_attr", attr_name))
        return all(remote.recv() for remote in self.remotes)

    def get_images(self) -> Sequence[np.ndarray | None]:
        return [None] * self.num_envs  # rendering happens in the main process only
