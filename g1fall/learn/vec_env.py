"""A vec env whose workers exchange actions and observations through shared memory.

SB3's SubprocVecEnv pays a pickled pipe round trip per env and step (~0.2–1 ms on a small VM, against
~0.5 ms of G1 physics per env step), and DummyVecEnv steps every env on the learner's core while the
other cores idle. Here, as in EnvPool or Sample Factory:

- observations, rewards, dones and actions live in shared memory (``multiprocessing`` raw arrays,
  NumPy views on both sides): a step moves no pickled data;
- each worker process steps a slice of the envs, and the main process steps a slice of its own instead
  of waiting, so on 2 cores both cores step envs;
- workers are woken by semaphores; they spin briefly before blocking, because waking a sleeping process
  costs more on small VMs than the learner needs to compute the next actions;
- infos cross a pipe only for envs whose episode ended (terminal observation, Monitor's episode
  statistics, the episode's reward terms): one env in 175 steps here;
- a worker that dies (crash, kill -9) makes the next step raise :class:`WorkerDied` within about a
  second instead of hanging; an exception inside a worker's env is raised in the main process.

It is an SB3 :class:`~stable_baselines3.common.vec_env.VecEnv`: VecNormalize, callbacks,
``env_method("set_progress", p)``, ``seed`` and resume work as with DummyVecEnv, and for the same env
functions and seeds it returns the same observations.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import signal
import time
import traceback
from collections.abc import Callable, Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.env_util import is_wrapped
from stable_baselines3.common.vec_env import SubprocVecEnv
from stable_baselines3.common.vec_env.base_vec_env import (
    CloudpickleWrapper,
    VecEnv,
    VecEnvIndices,
    VecEnvObs,
    VecEnvStepReturn,
)
from stable_baselines3.common.vec_env.util import obs_space_info

SPIN_SECONDS = 0.002  # a worker polls this long for the next command before it blocks (covers the policy's forward)
WAIT_SECONDS = 0.02  # the main process polls this long for a worker's slice before it blocks
POLL_SECONDS = 0.5  # blocking waits wake up this often to check that the other side is alive
_STEP, _CALL, _CLOSE = 1, 2, 3
_OK, _INFOS, _ERROR = 0, 1, 2


class WorkerDied(RuntimeError):
    """A worker process of :class:`SharedMemoryVecEnv` ended or failed; the message is one line."""


class _Buffers:
    """NumPy views of the shared arrays: observations per key, actions, rewards, dones, per-worker codes."""

    def __init__(self, raw: dict[str, Any], n_envs: int, obs_shapes: dict, obs_dtypes: dict, act_shape: tuple,
                 act_dtype: np.dtype, n_workers: int):
        self.raw = raw
        self.obs = {k: np.frombuffer(raw[f"obs:{k}"], dtype=obs_dtypes[k]).reshape(n_envs, *obs_shapes[k])
                    for k in obs_shapes}
        self.actions = np.frombuffer(raw["actions"], dtype=act_dtype).reshape(n_envs, *act_shape)
        self.rewards = np.frombuffer(raw["rewards"], dtype=np.float32)
        self.dones = np.frombuffer(raw["dones"], dtype=np.bool_)
        self.command = np.frombuffer(raw["command"], dtype=np.int32)  # main → worker: what to do next
        self.status = np.frombuffer(raw["status"], dtype=np.int32)  # worker → main: ok / infos on the pipe / error

    @staticmethod
    def allocate(ctx, n_envs: int, obs_shapes: dict, obs_dtypes: dict, act_shape: tuple, act_dtype: np.dtype,
                 n_workers: int) -> dict[str, Any]:
        def raw(dtype, shape) -> Any:
            return ctx.RawArray("b", max(1, int(np.dtype(dtype).itemsize * np.prod(shape, dtype=np.int64))))

        arrays = {f"obs:{k}": raw(obs_dtypes[k], (n_envs, *obs_shapes[k])) for k in obs_shapes}
        arrays["actions"] = raw(act_dtype, (n_envs, *act_shape))
        arrays["rewards"] = raw(np.float32, (n_envs,))
        arrays["dones"] = raw(np.bool_, (n_envs,))
        arrays["command"] = raw(np.int32, (n_workers,))
        arrays["status"] = raw(np.int32, (n_workers,))
        return arrays


def _split(n: int, weights: list[float]) -> list[list[int]]:
    """0..n-1 in consecutive slices sized in proportion to ``weights`` (largest remainder; each >= 1)."""
    w = np.asarray(weights, dtype=float) / np.sum(weights)
    sizes = np.maximum(1, np.floor(w * n).astype(int))
    while sizes.sum() > n:
        sizes[np.argmax(sizes)] -= 1
    for i in np.argsort(-(w * n - np.floor(w * n)), kind="stable")[: n - sizes.sum()]:
        sizes[i] += 1
    bounds = np.concatenate(([0], np.cumsum(sizes)))
    return [list(range(int(a), int(b))) for a, b in zip(bounds[:-1], bounds[1:])]


def _step_slice(envs: Sequence[gym.Env], indices: Sequence[int], buf: _Buffers) -> list[tuple[int, dict, dict]]:
    """Step ``envs`` (global ``indices``) with the actions in ``buf``; write obs/rewards/dones into ``buf``.

    Returns (index, info, reset_info) of the envs whose episode ended (then reset, as DummyVecEnv does).
    """
    ended = []
    for env, i in zip(envs, indices):
        ob, rew, terminated, truncated, info = env.step(buf.actions[i])
        done = terminated or truncated
        if done:
            info["TimeLimit.truncated"] = truncated and not terminated
            info["terminal_observation"] = ob
            ob, reset_info = env.reset()
            ended.append((i, info, reset_info))
        _write_obs(buf, i, ob)
        buf.rewards[i] = rew
        buf.dones[i] = done
    return ended


def _write_obs(buf: _Buffers, i: int, ob: Any) -> None:
    if None in buf.obs:
        buf.obs[None][i] = ob
    else:
        for k, dst in buf.obs.items():
            dst[i] = ob[k]


def pid_alive(pid: int) -> bool:
    """Whether process ``pid`` exists (a process of another user counts as alive)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _acquire(sem, spin: float, alive: Callable[[], bool]) -> bool:
    """Take ``sem``: poll it for ``spin`` s, then block, waking every POLL_SECONDS to check ``alive()``.

    The poll yields the core after every try, so that a spinning process never starves the one it
    waits for when there are more busy processes than cores.
    """
    deadline = time.perf_counter() + spin
    while time.perf_counter() < deadline:
        if sem.acquire(False):
            return True
        os.sched_yield()
    while not sem.acquire(True, POLL_SECONDS):
        if not alive():
            return False
    return True


def _call(envs: Sequence[gym.Env], name: str, data: Any) -> Any:
    """The non-step commands, on a worker's (or the main process's) own envs; ``data[0]`` = local indices."""
    local = data[0]
    if name == "reset":
        return [envs[j].reset(seed=seed, **({"options": opt} if opt else {})) for j, (seed, opt) in zip(local, data[1])]
    if name == "env_method":
        method, args, kwargs = data[1:]
        return [envs[j].get_wrapper_attr(method)(*args, **kwargs) for j in local]
    if name == "get_attr":
        return [envs[j].get_wrapper_attr(data[1]) for j in local]
    if name == "set_attr":
        return [setattr(envs[j], data[1], data[2]) for j in local]
    if name == "is_wrapped":
        return [is_wrapped(envs[j], data[1]) for j in local]
    if name == "spaces":
        return envs[0].observation_space, envs[0].action_space
    raise ValueError(f"unknown vec env command '{name}'")


def _worker(w: int, fns: CloudpickleWrapper, indices: list[int], raw: dict, layout: tuple, go, ready, remote,
            parent_pid: int) -> None:
    # Ctrl-C is the main process's to handle: it saves a checkpoint and closes the workers
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    envs: list[gym.Env] = []
    try:
        envs = [fn() for fn in fns.var]
        remote.send(("spaces", _call(envs, "spaces", ([0],))))
    except Exception:  # noqa: BLE001 — any failure to build an env is reported, not swallowed
        remote.send(("error", traceback.format_exc()))
        return
    buf = _Buffers(raw, *layout)
    parent_alive = lambda: pid_alive(parent_pid)  # noqa: E731 — not getppid(): forkserver is the parent
    while True:
        try:
            if not _acquire(go, SPIN_SECONDS, parent_alive):
                break  # the main process is gone
            command = int(buf.command[w])
            if command == _STEP:
                try:
                    ended = _step_slice(envs, indices, buf)
                    if ended:
                        remote.send(ended)
                    buf.status[w] = _INFOS if ended else _OK
                except Exception:  # noqa: BLE001 — forwarded to the main process, which raises it
                    remote.send(traceback.format_exc())
                    buf.status[w] = _ERROR
                ready.release()
            elif command == _CALL:
                name, data = remote.recv()
                try:
                    remote.send((True, _call(envs, name, data)))
                except Exception as exc:  # noqa: BLE001 — e.g. a bad env_method argument: raised in main
                    remote.send((False, exc))
            elif command == _CLOSE:
                break
        except (EOFError, BrokenPipeError):
            break  # the main process is gone
    for env in envs:
        env.close()


class SharedMemoryVecEnv(VecEnv):
    """``len(env_fns)`` envs: a slice in the main process, the rest in ``n_workers`` worker processes.

    :param env_fns: functions that build the envs (as for SubprocVecEnv).
    :param n_workers: worker processes (default: one per core beyond the main process's, at least one).
    :param main_share: envs the main process steps, as a fraction of one worker's share (default 1: an even
        split; benchmarks/train_speed.py measures 0.5 against 1).
    :param start_method: multiprocessing start method (default forkserver: children fork from a clean
        server, and step as fast as the main process; spawned children stepped 1.4× slower here).
    """

    def __init__(self, env_fns: list[Callable[[], gym.Env]], n_workers: int | None = None,
                 main_share: float = 1.0, start_method: str | None = None):
        n_envs = len(env_fns)
        if n_envs < 2:
            raise ValueError("SharedMemoryVecEnv needs at least 2 envs (use DummyVecEnv for one)")
        n_workers = n_workers or max(1, (os.cpu_count() or 2) - 1)
        n_workers = max(1, min(n_workers, n_envs - 1))
        # slice 0 is stepped by the main process, slice w + 1 by worker w
        self.slices = _split(n_envs, [main_share] + [1.0] * n_workers)
        self.where = [(p, j) for p, s in enumerate(self.slices) for j in range(len(s))]  # env -> (process, local)
        self.closed = False
        self.n_workers = n_workers
        start_method = start_method or ("forkserver" if "forkserver" in mp.get_all_start_methods() else "spawn")
        ctx = mp.get_context(start_method)

        self.local_envs = [env_fns[i]() for i in self.slices[0]]
        observation_space, action_space = self.local_envs[0].observation_space, self.local_envs[0].action_space
        self.num_envs = n_envs
        keys, shapes, dtypes = obs_space_info(observation_space)
        self._dict_obs = keys != [None]
        layout = (n_envs, shapes, dtypes, action_space.shape, action_space.dtype, n_workers)
        raw = _Buffers.allocate(ctx, *layout)
        self.buf = _Buffers(raw, *layout)

        self.go = [ctx.Semaphore(0) for _ in range(n_workers)]
        self.ready = [ctx.Semaphore(0) for _ in range(n_workers)]
        self.remotes, self.processes = [], []
        for w in range(n_workers):
            indices = self.slices[w + 1]
            remote, work_remote = ctx.Pipe()
            fns = CloudpickleWrapper([env_fns[i] for i in indices])
            process = ctx.Process(target=_worker, daemon=True, name=f"g1fall-env-{w}",
                                  args=(w, fns, indices, raw, layout, self.go[w], self.ready[w], work_remote,
                                        os.getpid()))
            process.start()
            work_remote.close()
            self.remotes.append(remote)
            self.processes.append(process)
        for w in range(n_workers):
            kind, payload = self._recv(w)
            if kind == "error":
                self.close()
                raise WorkerDied(f"vec env worker {w} could not build its envs: {payload.strip().splitlines()[-1]}")
        self.waiting = False
        super().__init__(n_envs, observation_space, action_space)  # asks the envs for render_mode

    # ------------------------------------------------------------------ liveness
    def _check(self, w: int) -> None:
        process = self.processes[w]
        if not process.is_alive():
            raise WorkerDied(f"vec env worker {w} (pid {process.pid}) died with exit code {process.exitcode}")

    def _recv(self, w: int) -> Any:
        remote = self.remotes[w]
        while not remote.poll(POLL_SECONDS):
            self._check(w)
        try:
            return remote.recv()
        except EOFError:
            self._check(w)
            raise WorkerDied(f"vec env worker {w} closed its pipe") from None

    def _signal(self, w: int, command: int) -> None:
        self._check(w)
        self.buf.command[w] = command
        self.go[w].release()

    # ------------------------------------------------------------------ stepping
    def step_async(self, actions: np.ndarray) -> None:
        self.buf.actions[:] = np.asarray(actions).reshape(self.buf.actions.shape)
        for w in range(self.n_workers):
            self._signal(w, _STEP)
        self.waiting = True

    def step_wait(self) -> VecEnvStepReturn:
        buf = self.buf
        infos: list[dict] = [{} for _ in range(self.num_envs)]
        self.reset_infos = [{} for _ in range(self.num_envs)]
        ended = _step_slice(self.local_envs, self.slices[0], buf)  # the main process's share, meanwhile
        for w in range(self.n_workers):
            if not _acquire(self.ready[w], WAIT_SECONDS, self.processes[w].is_alive):
                self.waiting = False
                self._check(w)
            status = int(buf.status[w])
            if status == _ERROR:
                self.waiting = False
                message = self._recv(w).strip().splitlines()
                raise WorkerDied(f"vec env worker {w} failed in env.step: {message[-1]}")
            if status == _INFOS:
                ended += self._recv(w)
        self.waiting = False
        for i, info, reset_info in ended:
            infos[i] = info
            self.reset_infos[i] = reset_info
        return self._obs_copy(), buf.rewards.copy(), buf.dones.copy(), infos

    def _obs_copy(self) -> VecEnvObs:
        if self._dict_obs:
            return {k: v.copy() for k, v in self.buf.obs.items()}
        return self.buf.obs[None].copy()

    def reset(self) -> VecEnvObs:
        args = [(self._seeds[i], self._options[i]) for i in range(self.num_envs)]
        results = self._call_all("reset", lambda s: ([args[i] for i in s],))
        for i, (ob, reset_info) in enumerate(results):
            _write_obs(self.buf, i, ob)
            self.reset_infos[i] = reset_info
        self._reset_seeds()
        self._reset_options()
        return self._obs_copy()

    # ------------------------------------------------------------------ commands by env index
    def _call_all(self, name: str, payload: Callable[[list[int]], tuple], indices: VecEnvIndices = None) -> list[Any]:
        """Run a command on the envs of ``indices`` (all by default); results in the order of the indices."""
        wanted = list(self._get_indices(indices))
        per: dict[int, list[int]] = {}
        for i in wanted:
            per.setdefault(self.where[i][0], []).append(i)
        results: dict[int, Any] = {}
        for p, ids in per.items():  # workers first, so that they run while the main process runs its share
            if p > 0:
                self._signal(p - 1, _CALL)
                self.remotes[p - 1].send((name, ([self.where[i][1] for i in ids], *payload(ids))))
        if 0 in per:
            local = _call(self.local_envs, name, ([self.where[i][1] for i in per[0]], *payload(per[0])))
            results.update(zip(per[0], local))
        for p, ids in per.items():
            if p > 0:
                ok, value = self._recv(p - 1)
                if not ok:
                    raise value
                results.update(zip(ids, value))
        return [results[i] for i in wanted]

    def env_method(self, method_name: str, *method_args, indices: VecEnvIndices = None, **method_kwargs) -> list[Any]:
        return self._call_all("env_method", lambda s: (method_name, method_args, method_kwargs), indices)

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        return self._call_all("get_attr", lambda s: (attr_name,), indices)

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        self._call_all("set_attr", lambda s: (attr_name, value), indices)

    def env_is_wrapped(self, wrapper_class: type[gym.Wrapper], indices: VecEnvIndices = None) -> list[bool]:
        return self._call_all("is_wrapped", lambda s: (wrapper_class,), indices)

    def get_images(self) -> Sequence[np.ndarray | None]:
        return [None] * self.num_envs  # rendering happens in the main process only

    def close(self) -> None:
        if self.closed:
            return
        self.closed = True
        for w, process in enumerate(self.processes):
            if process.is_alive():
                self.buf.command[w] = _CLOSE
                self.go[w].release()
        for process in self.processes:
            process.join(timeout=5)
            if process.is_alive():
                process.terminate()
        for remote in self.remotes:
            remote.close()
        for env in self.local_envs:
            env.close()


def close_promptly(venv: VecEnv) -> None:
    """Close ``venv`` (or the vec env a wrapper such as VecNormalize holds), also after Ctrl-C, SIGTERM or an
    error in the middle of a step.

    SB3's SubprocVecEnv.close first receives the replies of a step in flight; when the step was interrupted
    inside ``step_wait``, some replies were already received and close would wait forever for them. Its workers
    are terminated instead (they hold nothing that must be saved). Every other vec env closes as usual.
    """
    base = venv.unwrapped
    if isinstance(base, SubprocVecEnv) and base.waiting and not base.closed:
        for process in base.processes:
            process.terminate()
        for process in base.processes:
            process.join()
        for remote in base.remotes:
            remote.close()
        base.closed = True
    venv.close()
