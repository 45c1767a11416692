"""Work spread over a Ray cluster: connecting (one line for every way it fails), files shipped through Ray's object
store, and tasks in flight with a way out of every failure (never a hang).

Ray is g1fall's optional extra ``cluster`` (``pip install 'g1fall[cluster]'``); it is imported only when a command
runs with ``--ray``. The benchmark (:func:`g1fall.bench.benchmark.evaluate`) runs its configs as tasks here and
tuning (:mod:`g1fall.learn.tune`) its Optuna workers; every node needs the same g1fall, Ray and Python as the
machine that starts the command, and nothing else: no shared disk (policy files travel as objects, results come
back to the driver, which writes them).
"""

from __future__ import annotations

import hashlib
import logging
import os
import re
import socket
import tempfile
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

RAY_VERSION = "2.60.0"  # the cluster extra's pin (pyproject.toml)
LOCAL = "local"  # --ray alone: a Ray instance of this machine, started for the command and stopped after it
INSTALL = "pip install 'g1fall[cluster]'"
ADDRESSES = "local (a Ray instance on this machine), auto (the cluster this machine belongs to), ray://HOST:PORT " \
            "(Ray Client) or HOST:PORT (the head node's GCS)"
_HOST_PORT = re.compile(r"^(?:ray://)?(\[[0-9a-fA-F:]+\]|[A-Za-z0-9_.-]+):(\d{1,5})$")
REACH_TIMEOUT = 5.0  # s: a head node that does not answer a TCP connect in this long is unreachable
NO_CPU_PATIENCE = 60.0  # s: tasks left, and no node with the CPUs one needs for this long: the run stops


class ClusterError(ValueError):
    """A cluster that cannot be used (not installed, unreachable, another Ray version); one line."""


class RunStopped(ClusterError):
    """Tasks the cluster could not finish: what is done is kept, and the command goes on from there."""


class NoCapacity(RunStopped):
    """Tasks left that no alive node has the CPUs for."""


class TaskLost(RunStopped):
    """A task whose worker or node died (after Ray's retries); ``key`` names it."""

    def __init__(self, key: Any, message: str):
        super().__init__(message)
        self.key = key


def _ray():
    """The ``ray`` module; :class:`ClusterError` where the extra is not installed."""
    try:
        import ray
    except ImportError:
        raise ClusterError(f"--ray needs Ray, g1fall's optional extra 'cluster' (ray=={RAY_VERSION}): {INSTALL}") from None
    return ray


def check_address(address: str) -> None:
    """ClusterError (one line) for an address that is none of :data:`ADDRESSES`."""
    if address in (LOCAL, "auto") or _HOST_PORT.match(address):
        return
    raise ClusterError(f"bad --ray '{address}'; accepted: {ADDRESSES}")


def _reachable(address: str) -> None:
    """A HOST:PORT address answers a TCP connect within :data:`REACH_TIMEOUT` (Ray itself retries for minutes)."""
    m = _HOST_PORT.match(address)
    if m is None:
        return
    host, port = m[1].strip("[]"), int(m[2])
    try:
        with socket.create_connection((host, port), timeout=REACH_TIMEOUT):
            pass
    except OSError as exc:
        why = f"no answer in {REACH_TIMEOUT:g} s" if isinstance(exc, TimeoutError) else exc.strerror or type(exc).__name__
        raise ClusterError(f"cannot reach the Ray cluster at {address} ({why}); accepted: the address of a "
                           f"running cluster's head node (ray start --head prints it), or --ray alone for a local "
                           "instance") from None


@dataclass(frozen=True)
class Cluster:
    """What a command runs on: its address, alive nodes and CPUs (when it connected)."""

    address: str
    nodes: int
    cpus: int

    def describe(self) -> str:
        where = "a local Ray instance" if self.address == LOCAL else f"the Ray cluster at {self.address}"
        return f"{where}: {self.nodes} node{'s' * (self.nodes != 1)}, {self.cpus} CPU{'s' * (self.cpus != 1)}"


def first_line(exc: BaseException) -> str:
    """An exception's message on one line (at most 300 characters)."""
    text = " ".join(str(exc).split())
    return text[:300] or type(exc).__name__


@contextmanager
def connect(address: str) -> Iterator[Cluster]:
    """Connect this process to the cluster at ``address`` (``local``: start one here) for the block, and leave it
    after. Already connected (the command line connects before it writes anything, the library calls this again):
    the connection is reused and left open. :class:`ClusterError` (one line) for Ray not installed, a bad or
    unreachable address, a cluster of another Ray or Python version."""
    check_address(address)
    ray = _ray()
    if ray.is_initialized():
        yield _describe(ray, address)
        return
    _reachable(address)
    os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")  # no usage report from a benchmark
    # log_to_driver off: what a task has to say comes back as its result or its exception, not as Ray's log lines
    local = address == LOCAL
    try:
        ray.init(address=address, logging_level=logging.ERROR, log_to_driver=False, configure_logging=True,
                 **({"include_dashboard": False} if local else {}))
    except Exception as exc:  # Ray's own: ConnectionError (no cluster), RuntimeError (version mismatch), ...
        ray.shutdown()  # a refused connection leaves its half-made state behind otherwise
        text = first_line(exc)
        if "Version mismatch" in text:
            raise ClusterError(f"the Ray cluster at {address} runs another Ray or Python than this machine "
                               f"({text.removeprefix('Version mismatch: ')}); accepted: the same Ray ({INSTALL} "
                               f"installs ray=={RAY_VERSION}) and Python on every node") from None
        raise ClusterError(f"cannot connect to the Ray cluster at {address}: {text}; accepted: {ADDRESSES}") from None
    try:
        yield _describe(ray, address)
    finally:
        ray.shutdown()


def _describe(ray, address: str) -> Cluster:
    nodes = [n for n in ray.nodes() if n.get("Alive")]
    return Cluster(address, len(nodes), int(sum(n.get("Resources", {}).get("CPU", 0) for n in nodes)))


# ---------------------------------------------------------------------------- files
def sha256_of(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


@dataclass(frozen=True)
class Shipped:
    """A file put into the object store by the driver (:func:`ship`), fetched on a worker by :func:`fetch`."""

    name: str
    sha256: str
    ref: Any  # ray.ObjectRef of the file's bytes


def ship(path: Path, sha256: str) -> Shipped:
    """``path``'s bytes into the object store, with the sha256 the run recorded for it."""
    return Shipped(Path(path).name, sha256, _ray().put(Path(path).read_bytes()))


def fetch(shipped: Shipped, error: Callable[[str], Exception]) -> Path:
    """On a worker: the shipped file as a file of this node (kept per sha256 in the temporary folder, for the
    other tasks on it), its sha256 checked against the recorded one; ``error(line)`` is raised where it differs."""
    data = _ray().get(shipped.ref)
    got = sha256_of(data)
    if got != shipped.sha256:
        raise error(f"{shipped.name} arrived on {socket.gethostname()} with sha256 {got[:12]}…, the run records "
                    f"{shipped.sha256[:12]}…; accepted: rerun the command (the file changed while it was shipped)")
    folder = Path(tempfile.gettempdir()) / "g1fall-ray"
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{shipped.sha256}{Path(shipped.name).suffix}"
    if not path.is_file() or sha256_of(path.read_bytes()) != shipped.sha256:
        tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
        tmp.write_bytes(data)
        os.replace(tmp, path)
    return path


# ---------------------------------------------------------------------------- tasks
class Tasks:
    """Tasks of one function in flight on the cluster, each under a key; :meth:`next` gives them back as they
    finish.

    A task's own exception is raised as it is (not Ray's wrapper). A task whose worker or node died is retried by
    Ray ``retries`` times, then is :class:`TaskLost`. Tasks that no alive node has the CPUs for (the nodes that had
    them died) wait :data:`NO_CPU_PATIENCE`, then are :class:`NoCapacity`: a run ends, it never hangs."""

    def __init__(self, fn: Callable, num_cpus: float = 1, retries: int = 3):
        ray = _ray()
        self._ray = ray
        self.num_cpus = num_cpus
        self._remote = ray.remote(fn).options(num_cpus=num_cpus, max_retries=retries, retry_exceptions=False)
        self._keys: dict = {}

    def __len__(self) -> int:
        return len(self._keys)

    def submit(self, key: Any, *args: Any) -> None:
        self._keys[self._remote.remote(*args)] = key

    def next(self) -> tuple[Any, Any]:
        """(key, result) of the next task to finish."""
        ray = self._ray
        short_since = None
        while True:
            ready, _ = ray.wait(list(self._keys), num_returns=1, timeout=2.0)
            if ready:
                break
            if ray.cluster_resources().get("CPU", 0) >= self.num_cpus:
                short_since = None
            elif short_since is None:
                short_since = time.monotonic()
            elif time.monotonic() - short_since > NO_CPU_PATIENCE:
                raise NoCapacity(f"no node of the cluster has {self.num_cpus:g} CPUs left for the {len(self)} "
                                   f"tasks still to run (for {NO_CPU_PATIENCE:.0f} s)")
        ref = ready[0]
        key = self._keys.pop(ref)
        try:
            return key, ray.get(ref)
        except ray.exceptions.RayTaskError as exc:  # the task's own exception: as it is
            raise exc.cause from None
        except ray.exceptions.RayError as exc:  # its worker or node died (Ray retried it first)
            why = first_line(exc).split(". ")[0][:160]  # Ray's first sentence; the rest names its ids and logs
            raise TaskLost(key, f"a Ray worker died ({type(exc).__name__}: {why})") from None

    def cancel(self) -> None:
        """Stop every task in flight (their workers are killed)."""
        for ref in list(self._keys):
            try:
                self._ray.cancel(ref, force=True)
            except Exception:  # noqa: BLE001 - a task that ended meanwhile, a cluster gone
                pass
        self._keys.clear()
