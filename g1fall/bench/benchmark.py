"""Running the benchmark: configs × rollouts × algorithms over a process pool, written as they finish.

One task is one config. For each rollout the pre-event phase (walker standing or walking) is simulated
once and the state is snapshot; every algorithm then starts from that same state, so algorithms are
compared on paired rollouts, and the seed of a rollout depends only on (seed, config, rollout index):
the same seed gives the same numbers whatever the number of workers.

Output folder::

    summary.json                    {scenario: {algorithm: {metric: value, ...}}}
    metrics.csv                     one row per (scenario, config, algorithm, object, metric)
    configs.csv                     one row per (scenario, config, algorithm): object means, fall rate, speed
    cells.csv, directions.csv       per cell / push direction and algorithm: means, paired difference to ours,
                                    configs won, hardest cells (g1fall.bench.cells)
    raw/<scenario>/<config>/<algorithm>.npz   per-object upper means, per-rollout flags,
                                    per-timestep means over rollouts (for heatmaps)
    run.json                        the settings of the run (checked on --resume)
"""

from __future__ import annotations

import csv
import dataclasses
import hashlib
import json
import multiprocessing as mp
import os
import re
import shutil
import signal
import socket
import threading
import time
import zipfile
import zlib
from collections.abc import Callable, Iterable, Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from contextlib import ExitStack, contextmanager
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

from g1fall.bench import cluster
from g1fall.bench.cells import write_views
from g1fall.bench.controllers import DPC, ZTC, Controller, Crouch, LearnedPolicy, PolicyError, Walker
from g1fall.bench.detector import DEFAULT_FILE, RELEASE_FILE, DetectorConfig, FallDetector
from g1fall.bench.detector import load_config as load_detector_config
from g1fall.bench.metrics import METRICS, upper_mean
from g1fall.bench.rollout import Tick, from_event, pre_event, pre_event_holder
from g1fall.bench.scenarios import WALKER, WINDOW, Config, Grid, configs
from g1fall.bench.stats import bootstrap_ci, paired_comparison
from g1fall.contract import PAPER_MAPPING, SCRIPTED_CROUCH
from g1fall.sim.assets import AssetError, paper_policy, paper_policy_file, shipped_policy
from g1fall.sim.files import FolderInUse, lock_folder
from g1fall.sim.robot import JOINT_NAMES, World

ALGORITHMS = ("baseline", "ztc", "dpc", "crouch", "paper", "ours")
# the roles of learned policies: the shipped (or --policy) one, the paper method's, and named ones
LEARNED = ("ours", "paper", "learned")
PACKAGED = {"ours": shipped_policy, "paper": paper_policy}  # the learned built-ins and where their files are

A0_SUFFIX = "-a0"  # NAME-a0: the a = 0 controller of learned policy NAME (its mapping held at a = 0)
EXTRA_METRICS = ("contact_force_floor", "contact_force_self")
_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]*$")


def default_algorithms() -> tuple[str, ...]:
    """What ``g1fall evaluate`` runs without ``-a``: every built-in, ``paper`` where this g1fall has its file."""
    return tuple(a for a in ALGORITHMS if a != "paper" or paper_policy_file().is_file())


class BenchmarkError(ValueError):
    """Bad benchmark input; the message is one line naming the bad value and the accepted ones."""


TRIGGERS = ("oracle", "detector", "hold")
TRIGGER_SUFFIX = {"detector": "det", "hold": "hold"}


@dataclass(frozen=True)
class AlgorithmSpec:
    """What a worker needs to build an algorithm's controller (picklable)."""

    name: str
    # for learned roles: an .onnx file ("" = the shipped one) or a loaded policy (training's in-memory selection);
    # a run folder is exported to a file first (the command line does it, through g1fall.learn.export)
    policy: str | Path | Controller = ""
    # "oracle": take over at the event; "detector": when the fall detector fires, the walker holding until then;
    # "hold": when the hold's release rule (hyperparams/release.yml) fires, DPC's stiff hold holding from the event
    # until then
    trigger: str = "oracle"
    kind: str = ""  # "" = the built-in algorithm ``name``; "learned": policy ``policy`` named ``name``;
    # "a0": the a = 0 controller of the learned policy ``policy``

    @property
    def role(self) -> str:
        return self.kind or self.name

    @property
    def walks_through(self) -> bool:
        """Baseline: the walker stays in control through the event (it never takes over, nor waits for the
        detector)."""
        return self.role == "baseline"

    @property
    def label(self) -> str:
        """The name results are stored under: ``ours``, ``ours@det`` when triggered by the detector, ``ours@hold``
        when DPC holds until the hold's release rule fires."""
        if self.trigger == "oracle" or self.walks_through:
            return self.name
        return f"{self.name}@{TRIGGER_SUFFIX[self.trigger]}"


def parse_algorithms(texts: Sequence[str], policy: str = "") -> list[AlgorithmSpec]:
    """``-a`` values: built-in names, ``NAME=PATH`` (a learned policy: .onnx or run folder) and ``NAME-a0``
    (the a = 0 controller of learned policy NAME). ``policy`` is the file of ``ours`` ("" = shipped)."""
    specs: list[AlgorithmSpec] = []
    learned = {"ours": policy, "paper": ""}
    for text in texts:
        name, sep, path = text.partition("=")
        if sep:
            if not _NAME.match(name) or name in ALGORITHMS or name.endswith(A0_SUFFIX):
                raise BenchmarkError(f"bad algorithm name '{name}' in '{text}'; accepted: letters, digits, '_', "
                                     f"'.', '-', not a built-in ({', '.join(ALGORITHMS)}) and not ending in "
                                     f"'{A0_SUFFIX}'")
            if not path.strip():  # "" would be the shipped policy (or, as a path, the current folder)
                raise BenchmarkError(f"bad algorithm '{text}': no policy after '='; accepted: NAME=PATH, PATH an "
                                     "exported .onnx file or a g1fall train run folder")
            if not Path(path).exists():
                raise BenchmarkError(f"policy '{path}' of algorithm '{name}' not found; accepted: an exported "
                                     ".onnx file or a g1fall train run folder")
            learned[name] = path
            specs.append(AlgorithmSpec(name, path, kind="learned"))
        elif text in ALGORITHMS:
            specs.append(AlgorithmSpec(text, policy if text == "ours" else ""))
        elif text.endswith(A0_SUFFIX) and text.removesuffix(A0_SUFFIX) in learned:
            specs.append(AlgorithmSpec(text, learned[text.removesuffix(A0_SUFFIX)], kind="a0"))
        else:
            raise BenchmarkError(f"unknown algorithm '{text}'; accepted: {', '.join(ALGORITHMS)}, NAME=PATH "
                                 f"(a learned policy) or NAME{A0_SUFFIX} (its a = 0 controller)")
    labels = [s.name for s in specs]
    if len(set(labels)) != len(labels):
        raise BenchmarkError(f"algorithm named twice in {', '.join(texts)}; accepted: each name once")
    return specs


def with_a0_controllers(specs: Sequence[AlgorithmSpec]) -> list[AlgorithmSpec]:
    """``specs`` plus, for each learned policy whose a = 0 controller is not a built-in already, its own a = 0
    controller (``NAME-a0``: the crouch of its mapping, behind its gate), so that every table shows what learning
    adds beyond its a = 0 controller. Without a gate, the scripted crouch's mapping gives the crouch at a = 0 and
    the paper's mapping gives DPC (the same commands, so the same rollouts): those tables have it already."""
    out = list(specs)
    for s in specs:
        if s.role in LEARNED and f"{s.name}{A0_SUFFIX}" not in {o.name for o in out}:
            policy = learned_policy(s)
            # a = 0 releases a hold action's hold at once; a gate's hold is the gate's, whatever the network says
            if policy.actuation.without_hold() not in (SCRIPTED_CROUCH, PAPER_MAPPING) or policy.hold_gate is not None:
                out.append(AlgorithmSpec(f"{s.name}{A0_SUFFIX}", s.policy, s.trigger, kind="a0"))
    return out


def policy_path(spec: AlgorithmSpec) -> Path:
    """The .onnx file a learned (or a0) ``spec`` runs: its own, else its built-in's packaged file (``ours``,
    ``paper``, and their ``-a0`` controllers); :class:`~g1fall.sim.assets.AssetError` where that is missing."""
    if spec.policy:
        return Path(spec.policy)  # type: ignore[arg-type]
    return PACKAGED.get(spec.name.removesuffix(A0_SUFFIX), shipped_policy)()


def learned_policy(spec: AlgorithmSpec) -> LearnedPolicy:
    if not isinstance(spec.policy, (str, Path)):
        return spec.policy  # type: ignore[return-value]  # a loaded policy (or any controller, for ablations)
    try:
        return LearnedPolicy.load(policy_path(spec))
    except (PolicyError, AssetError) as exc:
        raise BenchmarkError(str(exc)) from None


def check_policies(specs: Sequence[AlgorithmSpec]) -> None:
    """Load every learned policy of ``specs`` once here, so that a bad file is one :class:`BenchmarkError` before
    anything is written or simulated, not an error in a worker."""
    for spec in specs:
        if spec.role in (*LEARNED, "a0"):
            learned_policy(spec)


def make_controller(spec: AlgorithmSpec, walker: Walker) -> Controller:
    role = spec.role
    if role == "baseline":
        return walker  # the walker keeps running through the fall
    if role == "ztc":
        return ZTC()
    if role == "dpc":
        return DPC()
    if role == "crouch":
        return Crouch()
    if role in LEARNED:
        return learned_policy(spec)
    if role == "a0":
        policy = learned_policy(spec)
        return Crouch(policy.actuation.without_hold(), policy.hold_gate, policy.release_rule)
    raise BenchmarkError(f"unknown algorithm '{spec.name}'; accepted: {', '.join(ALGORITHMS)}")


# ---------------------------------------------------------------------------- one config
GATE_TRIGGER = {"walker": "detector", "hold": "hold", "network": "oracle"}  # FaultGate.route → the trigger run


def event_trigger(spec: AlgorithmSpec, ctrl: Controller, cfg: Config) -> str:
    """``spec``'s trigger in ``cfg``: a gated policy (and its a = 0 controller) meets the events its
    :class:`~g1fall.contract.FaultGate` routes to the walker as ``--trigger detector`` does (the walker keeps control
    until the deployed fall detector fires), those it holds with DPC's stiff hold ("hold", released by the policy's
    own rule) and every other one at the event; any other algorithm keeps ``spec.trigger``."""
    gate = getattr(ctrl, "hold_gate", None)
    if spec.trigger == "oracle" and gate is not None:
        return GATE_TRIGGER[gate.route(cfg.broken, cfg.speed)]
    return spec.trigger


def replay(
    cfg: Config, spec: AlgorithmSpec, seed: int, rollout: int, world: World,
    on_pre_tick: Tick | None = None, on_tick: Tick | None = None, window: float | None = None,
    release: DetectorConfig | None = None,
) -> dict[str, np.ndarray]:
    """One rollout of one algorithm, exactly as :func:`run_config` runs it, its trigger included (for rendering
    and checks); recorded for ``window`` s from the event (default: the config's window)."""
    world.apply_shift(cfg.shift)
    walker = Walker(WALKER)
    ctrl = make_controller(spec, walker)
    trigger = event_trigger(spec, ctrl, cfg)
    holder = walker if pre_event_holder(cfg, spec.walks_through, trigger == "detector") == "walker" else DPC()
    _, history = pre_event(world, holder, cfg, np.random.default_rng(cfg.seed(seed, rollout)), on_pre_tick)
    watcher, detector = _watch(spec, ctrl, trigger, holder, release)
    arrays, _ = from_event(world, cfg, ctrl, world.get_state(), history, takes_over=not spec.walks_through,
                           holder=watcher, detector=detector, on_tick=on_tick,
                           window=cfg.window if window is None else window)
    return arrays


def _watch(
    spec: AlgorithmSpec, ctrl: Controller, trigger: str, holder: Controller, release: DetectorConfig | None,
) -> tuple[Controller | None, FallDetector | None]:
    """Who holds the robot after the event and what lets ``ctrl`` take over: (None, None) at the event; the
    pre-event ``holder`` until the fall detector fires ("detector"); DPC until the hold's release rule fires
    ("hold": ``release``, else the gated policy's own rule, else ``hyperparams/release.yml``)."""
    if trigger == "oracle" or spec.walks_through:
        return None, None
    if trigger == "detector":
        return holder, FallDetector(_rule_file(DEFAULT_FILE))
    gated = spec.trigger == "oracle"  # held by the policy's gate, not by --trigger hold
    rule = getattr(ctrl, "release_rule", None) if gated else release
    return DPC(), FallDetector(rule or _rule_file(RELEASE_FILE))


@lru_cache(maxsize=4)
def _rule_file(path: Path) -> DetectorConfig:
    """hyperparams/detector.yml or release.yml, read once per process (a rollout builds its detector from it)."""
    return load_detector_config(path)


def run_config(
    cfg: Config, algorithms: Sequence[AlgorithmSpec], n_rollouts: int, seed: int, world: World | None = None,
    release: DetectorConfig | None = None,
) -> dict[str, dict[str, np.ndarray]]:
    """All rollouts of one config for each algorithm: upper means, flags and per-step means.

    Before the event the walker walks (walk scenarios) or, in stance scenarios, DPC holds the robot
    for every algorithm but Baseline, which stands under the walker (the paper's stance policy): a
    stiff PD snapping from the walker's stance to the default pose topples the robot unpushed. An
    algorithm that waits for the fall detector stands under the walker too, which keeps control until
    the detector fires (what a deployed robot does). With the "hold" trigger the pre-event phase is the
    oracle's and DPC holds from the event until the hold's release rule (``hyperparams/release.yml``: the
    detector's keys, with thresholds for a stiff hold; ``release`` overrides it) fires: a fall controller that
    does not drop a robot the stiff hold keeps up. Algorithms that share a pre-event holder start from the same
    snapshot.
    """
    try:
        return _run_config(cfg, algorithms, n_rollouts, seed, world or World(), release)
    except PolicyError as exc:  # a network that fails at run time: one line, in a worker as in this process
        raise BenchmarkError(str(exc)) from None


def _run_config(
    cfg: Config, algorithms: Sequence[AlgorithmSpec], n_rollouts: int, seed: int, world: World,
    release: DetectorConfig | None,
) -> dict[str, dict[str, np.ndarray]]:
    world.apply_shift(cfg.shift)  # the nominal model unless this config shifts the physics
    walker = Walker(WALKER)
    specs = {a.label: a for a in algorithms}
    controllers = {a.label: make_controller(a, walker) for a in algorithms}  # Baseline's is the walking holder
    triggers = {name: event_trigger(specs[name], ctrl, cfg) for name, ctrl in controllers.items()}

    def holder_of(label: str) -> str:
        return pre_event_holder(cfg, specs[label].walks_through, triggers[label] == "detector")

    holders = {"walker": walker, "dpc": DPC()}
    per_alg: dict[str, dict[str, list]] = {a.label: {} for a in algorithms}
    speeds = []
    for r in range(n_rollouts):
        speed = None
        for holder in sorted({holder_of(n) for n in controllers}, reverse=True):  # walker first
            rng = np.random.default_rng(cfg.seed(seed, r))  # same noise and event time for every holder
            achieved, history = pre_event(world, holders[holder], cfg, rng)
            speed = achieved if speed is None else speed
            state = world.get_state()
            walker_state = walker.snapshot()
            for name, ctrl in controllers.items():
                if holder_of(name) != holder:
                    continue
                walker.restore(walker_state)
                spec = specs[name]
                watcher, detector = _watch(spec, ctrl, triggers[name], holders[holder], release)
                arrays, unstable = from_event(world, cfg, ctrl, state, history, takes_over=not spec.walks_through,
                                              holder=watcher, detector=detector, window=cfg.window)
                arrays["unstable"] = np.array(unstable)
                for key, value in arrays.items():
                    per_alg[name].setdefault(key, []).append(value)
        speeds.append(speed)
    return {name: aggregate(lists, speeds, cfg.window, world.dt) for name, lists in per_alg.items()}


ROLLOUT_FLAGS = ("fell", "inverted", "inverted_time", "critical_touch_time", "hand_touch_time", "unstable",
                 "trigger_time")


def aggregate(lists: dict[str, list], speeds: Sequence[float], window: float, dt: float) -> dict[str, np.ndarray]:
    """One algorithm's result file from its rollouts: ``lists`` maps each key of a recorded window
    (:func:`g1fall.bench.rollout.record_window`'s arrays, plus ``unstable``) to its values per rollout; the upper
    means over the stable rollouts, the per-step means and the per-rollout flags (what :func:`save_result` writes).
    The sim bridge (``g1fall sim-bridge``) writes its rollouts over DDS through it too."""
    out: dict[str, np.ndarray] = {"achieved_speed": np.array(speeds)}
    # a numerically unstable rollout ended early and its values are not physics: leave it out
    stable = [i for i, u in enumerate(lists["unstable"]) if not u]
    for key in METRICS + EXTRA_METRICS:
        if stable:
            stacked = np.stack([lists[key][i] for i in stable])  # (N, T, objects)
            out[key] = upper_mean(stacked)
            out[f"{key}_per_step"] = stacked.mean(axis=0).astype(np.float32)
        else:
            full = max(lists[key], key=len)
            out[key] = np.full(full.shape[-1], np.nan)
            out[f"{key}_per_step"] = np.full((int(round(window / dt)), full.shape[-1]), np.nan, np.float32)
    for key in ROLLOUT_FLAGS:
        out[key] = np.array(lists[key])
    return out


# ---------------------------------------------------------------------------- a whole evaluation
_WORKER_WORLD: World | None = None


def _worker_init() -> None:
    global _WORKER_WORLD
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the main process's: it terminates the workers
    _WORKER_WORLD = World()


def _ship_key(spec: AlgorithmSpec) -> str:
    """The file a learned (or a0) spec runs, as the Ray tasks look it up: its path, or its packaged built-in's name
    (``ours`` and ``paper`` both say "" for their own files)."""
    return str(spec.policy) if spec.policy else f"<{spec.name.removesuffix(A0_SUFFIX)}>"


def _ray_config(cfg: Config, algorithms: tuple[AlgorithmSpec, ...], n_rollouts: int, seed: int,
                files: dict[str, cluster.Shipped]) -> dict[str, dict[str, np.ndarray]]:
    """One config on a Ray worker: its learned policies fetched from the object store (each file's sha256 checked
    against run.json's), the results sent back to the driver, which writes them."""
    global _WORKER_WORLD
    try:
        if _WORKER_WORLD is None:
            _WORKER_WORLD = World()
        here = [dataclasses.replace(a, policy=str(cluster.fetch(files[_ship_key(a)], BenchmarkError)))
                if _ship_key(a) in files else a for a in algorithms]
        return run_config(cfg, here, n_rollouts, seed, world=_WORKER_WORLD)
    except AssetError as exc:  # a node without the walking policies (holosoma-inference) or the robot's files
        raise BenchmarkError(f"on Ray node {socket.gethostname()}: {exc}") from None


def _run_on_ray(todo: list[tuple], out: Path, retries: int) -> Iterator[Config]:
    """The tasks on the Ray cluster this process is connected to (:func:`_connected`), one config each; each
    config's results are written here as it comes back. A task whose node died is retried by Ray ``retries`` times; after that, or when no node is left to
    run the rest, the run stops with one line naming --resume (the finished configs are kept), never a hang."""
    try:
        files: dict[str, cluster.Shipped] = {}
        for _, algs, _, _ in todo:
            for a in algs:
                if a.role in (*LEARNED, "a0") and _ship_key(a) not in files:
                    files[_ship_key(a)] = cluster.ship(policy_path(a), policy_sha256(a) or "")
        tasks = cluster.Tasks(_ray_config, num_cpus=1, retries=retries)
        try:
            for i, (cfg, algs, n, seed) in enumerate(todo):
                tasks.submit(i, cfg, algs, n, seed, files)
            while len(tasks):
                i, results = tasks.next()
                cfg = todo[i][0]
                for name, result in results.items():
                    save_result(out, cfg, name, result)
                yield cfg
        finally:
            tasks.cancel()  # a failure, Ctrl-C or a consumer that stopped: nothing left running
    except cluster.RunStopped as exc:
        raise BenchmarkError(f"{exc}; finished configs are kept in {out}: rerun the same command with --resume") \
            from None
    except ImportError as exc:  # a node without g1fall (or another version of it)
        raise BenchmarkError(f"a Ray worker cannot run g1fall ({cluster.first_line(exc)}); accepted: the same "
                             f"g1fall, {cluster.INSTALL}, on every node") from None


def _worker_run(args: tuple) -> Config:
    """Run one config and write its results (the worker, not the main process, saves them): what goes back over
    the pipe is the config alone, a message small enough to be written atomically. A worker killed while it sent
    a large result left a partial message that ProcessPoolExecutor's reader waited on forever (seen in a test
    under load)."""
    cfg, algorithms, n_rollouts, seed, out = args
    for name, result in run_config(cfg, algorithms, n_rollouts, seed, world=_WORKER_WORLD).items():
        save_result(out, cfg, name, result)
    return cfg


def raw_path(out: Path, cfg: Config, algorithm: str) -> Path:
    return out / "raw" / cfg.scenario / cfg.id / f"{algorithm}.npz"


TMP_SUFFIX = ".tmp.npz"  # a result being written; never read, removed by the next evaluate of the folder


def disk_error(out: Path, path: Path, exc: OSError) -> BenchmarkError:
    """The one line of a write that failed (a full disk, a quota): the folder, and how to go on."""
    return BenchmarkError(f"cannot write {path} ({exc.strerror or exc}): the evaluation in {out} stopped; finished "
                          "configs are kept: free space and rerun the same command with --resume")


def write_atomic(out: Path, path: Path, write: Callable[[Path], None]) -> None:
    """``write(tmp)`` then rename ``tmp`` to ``path``: a failed or killed write never leaves a partial ``path``
    (nor its temporary file); a failed one is :func:`disk_error`."""
    tmp = path.with_name(f".{path.name}.tmp")
    try:
        write(tmp)
        os.replace(tmp, path)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        raise disk_error(out, path, exc) from None


def save_result(out: Path, cfg: Config, algorithm: str, result: dict[str, np.ndarray]) -> None:
    path = raw_path(out, cfg, algorithm)
    tmp = path.with_suffix(TMP_SUFFIX)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        np.savez_compressed(tmp, **result)
        os.replace(tmp, path)  # a killed run never leaves a half-written result behind
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        raise disk_error(out, path, exc) from None


# what every result file holds (write_summary reads them); files of older versions may lack the other flags
RESULT_KEYS = (*METRICS, *EXTRA_METRICS, "fell", "critical_touch_time", "unstable", "achieved_speed")


def _damaged(path: Path, why: str) -> BenchmarkError:
    return BenchmarkError(f"damaged result {path} ({why}); accepted: delete it and rerun the same command with "
                          "--resume (its config is run again), or a new --out")


def load_result(out: Path, cfg: Config, algorithm: str, keys_only: bool = False) -> dict[str, np.ndarray] | None:
    """One result file (None where there is none); :class:`BenchmarkError` (one line) for a damaged one: not a
    readable .npz, or without a key every result has. ``keys_only``: check the file's index alone (a resume checks
    every file it keeps so, before it runs), returning {}."""
    path = raw_path(out, cfg, algorithm)
    if not path.is_file():
        return None
    try:
        with np.load(path, allow_pickle=False) as f:
            missing = [k for k in RESULT_KEYS if k not in f.files]
            if missing:
                raise _damaged(path, f"no {', '.join(missing[:3])}{', ...' if len(missing) > 3 else ''}")
            return {} if keys_only else {k: f[k] for k in f.files}
    except (OSError, ValueError, EOFError, zipfile.BadZipFile, zlib.error) as exc:
        if isinstance(exc, BenchmarkError):
            raise
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise _damaged(path, f"not a readable .npz: {first[:120]}") from None


def policy_sha256(spec: AlgorithmSpec) -> str | None:
    """sha256 of the .onnx file a learned (or a0) ``spec`` runs ("" for a built-in); None for an in-memory
    policy, whose results a resume cannot check."""
    if spec.role not in (*LEARNED, "a0"):
        return ""
    if not isinstance(spec.policy, (str, Path)):
        return None
    try:
        path = policy_path(spec)
        digest = hashlib.sha256()
        with open(path, "rb") as fh:
            for block in iter(lambda: fh.read(1 << 20), b""):
                digest.update(block)
    except (OSError, AssetError) as exc:
        raise BenchmarkError(f"cannot read policy '{spec.policy}' of algorithm '{spec.name}': "
                             f"{getattr(exc, 'strerror', None) or exc}") from None
    return digest.hexdigest()


def run_settings(configs: Sequence[Config], algorithms: Sequence[AlgorithmSpec], per_scenario: dict[str, int],
                 seed: int) -> dict:
    """What ``run.json`` records: everything a resume must match for the finished results to belong to this run
    (rollouts, seed, push model, recorded window, the grid's config ids, and per algorithm label its trigger, role and policy hash)."""
    scen = sorted({c.scenario for c in configs})
    settings: dict = {"n_rollouts": {s: per_scenario[s] for s in scen}, "seed": seed}
    pushes = sorted({(c.push_duration, c.push_profile) for c in configs if c.is_push})
    if len(pushes) == 1:
        settings["push_duration"], settings["push_profile"] = pushes[0]
    elif pushes:
        settings["pushes"] = [list(p) for p in pushes]
    windows = sorted({c.window for c in configs})
    settings["window"] = windows[0] if len(windows) == 1 else windows
    settings["configs"] = [f"{c.scenario}/{c.id}" for c in configs]
    settings["algorithms"] = {a.label: {"trigger": a.trigger, "role": a.role, "policy_sha256": policy_sha256(a)}
                              for a in algorithms}
    return settings


RESUME_KEYS = ("n_rollouts", "seed", "push_duration", "push_profile", "pushes", "window", "configs", "algorithms")


def _describe(key: str, value) -> str:
    """A short form of a run.json value for the one-line resume refusal."""
    if value is None:
        return "(none)"
    if key == "configs":
        return f"{len(value)} configs ({', '.join(value[:2])}{', …' if len(value) > 2 else ''})"
    if key == "algorithms":
        return ", ".join(f"{label}[{(v.get('policy_sha256') or '')[:8]}]" if v.get("policy_sha256") else label
                         for label, v in value.items())
    return json.dumps(value)


def _bad_run_json(run: dict) -> str | None:
    """What is wrong with a run.json's recorded settings (the keys :func:`check_resume` compares), None if
    nothing: each of the type :func:`run_settings` writes."""
    def number(v) -> bool:
        return isinstance(v, (int, float)) and not isinstance(v, bool)

    configs, algorithms, rollouts = run.get("configs"), run.get("algorithms"), run.get("n_rollouts")
    if not isinstance(configs, list) or not configs or not all(isinstance(c, str) for c in configs):
        return f"configs {json.dumps(configs)[:60]}: expected a list of config ids"
    if not isinstance(algorithms, dict) or not algorithms:
        return f"algorithms {json.dumps(algorithms)[:60]}: expected {{label: {{trigger, role, policy_sha256}}}}"
    for label, entry in algorithms.items():
        if not (isinstance(entry, dict) and isinstance(entry.get("role"), str) and isinstance(entry.get("trigger"), str)
                and isinstance(entry.get("policy_sha256"), (str, type(None)))):
            return f"algorithms.{label} {json.dumps(entry)[:60]}: expected {{trigger, role, policy_sha256}}"
    if rollouts is not None and not (isinstance(rollouts, dict) and all(
            isinstance(n, int) and not isinstance(n, bool) and n >= 1 for n in rollouts.values())):
        return f"n_rollouts {json.dumps(rollouts)[:60]}: expected {{scenario: rollouts}}"
    if "seed" in run and not (isinstance(run["seed"], int) and not isinstance(run["seed"], bool)):
        return f"seed {json.dumps(run['seed'])[:60]}: expected an integer"
    window = run.get("window")
    if window is not None and not (number(window) or isinstance(window, list) and all(number(w) for w in window)):
        return f"window {json.dumps(window)[:60]}: expected seconds"
    return None


def check_resume(out: Path, settings: dict) -> dict:
    """Refuse (:class:`BenchmarkError`, one line) a ``--resume`` whose settings differ from those ``out/run.json``
    recorded: finished results are only kept when they are results of this very run. Returns what run.json
    recorded (``{}`` for a new folder)."""
    run_file = out / "run.json"
    if not run_file.is_file():
        if any((out / "raw").glob("*/*/*.npz")):
            raise BenchmarkError(f"--resume: {out} holds results but no run.json to check them against; "
                                 "accepted: a folder written by g1fall evaluate, or a new --out")
        return {}
    try:
        previous = json.loads(run_file.read_text())
    except (OSError, ValueError) as exc:
        raise BenchmarkError(f"--resume: cannot read {run_file} ({exc}); accepted: a folder written by "
                             "g1fall evaluate, or a new --out") from None
    if not isinstance(previous, dict) or not {"configs", "algorithms"} <= set(previous):
        raise BenchmarkError(f"--resume: {run_file} was written by an older g1fall and does not record the grid and "
                             "algorithms; accepted: rerun without --resume into a new --out")
    if (why := _bad_run_json(previous)) is not None:
        raise BenchmarkError(f"--resume: {run_file} is damaged ({why}); accepted: a folder written by g1fall "
                             "evaluate, or a new --out")
    for entry in (previous["algorithms"] if isinstance(previous["algorithms"], dict) else {}).values():
        if isinstance(entry, dict) and entry.get("role") == "prior":  # older run.json files: the a0 role's old name
            entry["role"] = "a0"
    for key in RESUME_KEYS:
        old, new = previous.get(key), settings.get(key)
        if key == "window" and old is None:
            old = WINDOW  # run.json before the window was recorded: every run recorded 3 s
        if key == "configs" and old is not None and new is not None and sorted(old) == sorted(new):
            continue
        if key == "algorithms" and any(v.get("policy_sha256") is None for v in (new or {}).values()):
            raise BenchmarkError("--resume cannot check an in-memory policy against the results in "
                                 f"{out}; accepted: policies given as files, or no --resume")
        if key == "algorithms" and old is not None and new is not None:
            # algorithms may be added to (or left out of) a finished run: each runs on the same seeded rollouts;
            # a label that is in both must be the very same controller
            old, new = ({k: v for k, v in d.items() if k in old and k in new} for d in (old, new))
        if old != new:
            what = {"configs": "grid", "algorithms": "algorithms (label[policy sha256])"}.get(key, key)
            raise BenchmarkError(f"--resume with different settings: {out} holds {what} {_describe(key, old)}, "
                                 f"this run asks {_describe(key, new)}; accepted: the same command as the run "
                                 "in that folder, or a new --out")
    return previous


def evaluate(
    configs: Sequence[Config],
    algorithms: Sequence[AlgorithmSpec],
    n_rollouts: int | dict[str, int],
    seed: int,
    out: Path,
    workers: int = 1,
    resume: bool = False,
    progress: Callable[[Config], None] | None = None,
    replace: Sequence[str] = (),
    ray: str | None = None,
    ray_retries: int = 3,
) -> dict:
    """Run every (config, algorithm) not yet in ``out`` and write the summary files; returns the summary.

    ``ray``: run the configs as tasks on the Ray cluster at that address (:mod:`g1fall.bench.cluster`; ``local``
    starts one on this machine) instead of ``workers`` processes, a task whose node dies retried ``ray_retries``
    times by Ray: the same files, the same numbers.

    ``n_rollouts`` is one count for all configs or a count per scenario. With ``resume``, the labels in ``replace``
    (and their a = 0 controllers) are run afresh: their results in ``out`` are dropped first (:func:`forget`), so
    that a new policy file takes an old one's place beside results that stay (a shipped policy's paper-size run
    reruns the policy, not the baselines). ``out`` is locked meanwhile (:func:`g1fall.sim.files.lock_folder`:
    a second evaluation into it is refused), and every refusal comes before the first write (:func:`check_run`).
    """
    with _connected(ray):  # before the folder's lock: an unreachable cluster has written nothing
        try:
            lock = lock_folder(out)
        except FolderInUse as exc:
            raise BenchmarkError(str(exc)) from None
        except OSError as exc:
            raise BenchmarkError(f"cannot write to '{out}': {exc.strerror or exc}") from None
        with lock:
            return _evaluate(configs, algorithms, n_rollouts, seed, out, workers, resume, progress, replace, ray,
                             ray_retries)


@contextmanager
def _connected(address: str | None) -> Iterator[None]:
    """Connected to the Ray cluster at ``address`` for the block (none: nothing to do); a cluster that cannot be
    used is one :class:`BenchmarkError` line."""
    if address is None:
        yield
        return
    with ExitStack() as stack:
        try:
            stack.enter_context(cluster.connect(address))
        except cluster.ClusterError as exc:
            raise BenchmarkError(str(exc)) from None
        yield


def _replaced(algorithms: Sequence[AlgorithmSpec], replace: Sequence[str]) -> list[str]:
    """The labels ``--replace`` reruns: every trigger's results of the names, and their a = 0 controllers' (the
    same policy file)."""
    return [a.label for a in algorithms if a.name in replace or a.name.removesuffix(A0_SUFFIX) in replace]


def check_run(configs: Sequence[Config], algorithms: Sequence[AlgorithmSpec], n_rollouts: int | dict[str, int],
              seed: int, out: Path, resume: bool = False, replace: Sequence[str] = ()) -> dict:
    """Everything :func:`evaluate` refuses (:class:`BenchmarkError`, one line), checked without writing: a
    ``--replace`` without ``--resume`` or of another algorithm, a ``--resume`` whose settings differ from
    ``out/run.json`` (the replaced labels aside: they run afresh) or that would keep a damaged result. Returns the
    settings run.json will record. The command line calls it before it puts the exported policies into ``out``."""
    scen = sorted({c.scenario for c in configs})
    per_scenario = n_rollouts if isinstance(n_rollouts, dict) else {s: n_rollouts for s in scen}
    settings = run_settings(configs, algorithms, per_scenario, seed)
    if replace:
        if not resume:
            raise BenchmarkError("--replace needs --resume (it replaces an algorithm's results in a finished run); "
                                 "accepted: --resume --replace LABEL")
        names = list(dict.fromkeys(a.name for a in algorithms))
        for name in replace:
            if name not in names:
                raise BenchmarkError(f"bad --replace '{name}'; accepted: an algorithm of this command: "
                                     f"{', '.join(names)}")
    if resume:  # keep the algorithms of the earlier run in run.json and in the summary
        replaced = _replaced(algorithms, replace)
        kept = {k: v for k, v in settings["algorithms"].items() if k not in replaced}
        previous = check_resume(out, {**settings, "algorithms": kept}).get("algorithms", {})
        settings["algorithms"] = {**{k: v for k, v in previous.items() if k not in replaced}, **settings["algorithms"]}
        for cfg in configs:  # a damaged result that would be kept: one line now, not after the run
            for label in settings["algorithms"]:
                if label not in replaced:
                    load_result(out, cfg, label, keys_only=True)
    return settings


def _evaluate(configs: Sequence[Config], algorithms: Sequence[AlgorithmSpec], n_rollouts: int | dict[str, int],
              seed: int, out: Path, workers: int, resume: bool, progress: Callable[[Config], None] | None,
              replace: Sequence[str], ray: str | None = None, ray_retries: int = 3) -> dict:
    """:func:`evaluate` in its locked folder."""
    scen = sorted({c.scenario for c in configs})
    per_scenario = n_rollouts if isinstance(n_rollouts, dict) else {s: n_rollouts for s in scen}
    settings = check_run(configs, algorithms, n_rollouts, seed, out, resume, replace)
    if ray is not None and any(policy_sha256(a) is None for a in algorithms):
        raise BenchmarkError("--ray ships policies to the workers as files; accepted: policies given as .onnx "
                             "files or run folders")
    run_file = out / "run.json"
    if replace:  # only once every check has passed: forget deletes results
        forget(out, _replaced(algorithms, replace))
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise disk_error(out, out, exc) from None
    clear_leftovers(out)
    write_atomic(out, run_file, lambda tmp: tmp.write_text(json.dumps(settings, indent=1)))
    todo = []
    for cfg in configs:
        missing = [a for a in algorithms if not (resume and raw_path(out, cfg, a.label).is_file())]
        if missing:
            todo.append((cfg, tuple(missing), per_scenario[cfg.scenario], seed))
        elif progress:
            progress(cfg)
    tasks = _run_tasks(todo, workers, out) if ray is None else _run_on_ray(todo, out, ray_retries)
    for cfg in tasks:
        if progress:
            progress(cfg)
    labels = settings["algorithms"]
    return write_summary(out, configs, list(labels), learned=[k for k, v in labels.items() if v["role"] in LEARNED])


SUMMARY_FILES = ("metrics.csv", "configs.csv", "cells.csv", "directions.csv", "summary.json")  # summary.json last
SUMMARY_TMP = ".summary.tmp"  # write_summary's folder of files being written


def clear_leftovers(out: Path) -> None:
    """Before an evaluation writes into ``out``: remove what an earlier one left half-done (results being written
    when it stopped, a summary being written) and the summary files, which describe the folder as it was and are
    written anew at the end: a run that stops before then leaves no summary that a report would read as this
    run's."""
    for tmp in (out / "raw").glob(f"*/*/*{TMP_SUFFIX}"):
        tmp.unlink(missing_ok=True)
    shutil.rmtree(out / SUMMARY_TMP, ignore_errors=True)
    for name in SUMMARY_FILES:
        (out / name).unlink(missing_ok=True)


def forget(out: Path, labels: Sequence[str]) -> None:
    """Drop ``labels``' results from a finished run in ``out``: their raw files first, then their run.json entries
    (a kill between the two leaves run.json naming the old policy, which a resume with a new file refuses, never
    a run.json that lets a new file pick up the old results)."""
    for label in labels:
        for path in (out / "raw").glob(f"*/*/{label}.npz"):
            path.unlink()
    run_file = out / "run.json"
    try:
        settings = json.loads(run_file.read_text())
    except (OSError, ValueError):
        return  # no run (or an unreadable run.json: check_resume says so)
    if isinstance(settings, dict) and isinstance(settings.get("algorithms"), dict):
        settings["algorithms"] = {k: v for k, v in settings["algorithms"].items() if k not in labels}
        tmp = run_file.with_suffix(".json.tmp")
        tmp.write_text(json.dumps(settings, indent=1))
        os.replace(tmp, run_file)


def _run_tasks(todo: list[tuple], workers: int, out: Path) -> Iterable[Config]:
    """Run the tasks (in this process, or over ``workers`` spawned processes), save their results into ``out`` and
    yield each config as it finishes.

    A worker that dies (kill -9, out of memory) breaks the pool: every pending task fails at once and this
    raises a :class:`BenchmarkError` instead of waiting forever for the lost task. Workers ignore SIGINT, so a
    Ctrl-C reaches this process only; it terminates them and re-raises.
    """
    if workers <= 1 or len(todo) <= 1:
        world = World()
        for cfg, algs, n, seed in todo:
            for name, result in run_config(cfg, algs, n, seed, world=world).items():
                save_result(out, cfg, name, result)
            yield cfg
        return
    ctx = mp.get_context("spawn")  # no fork of onnxruntime / torch state
    before = set(mp.active_children())
    pool = ProcessPoolExecutor(min(workers, len(todo)), mp_context=ctx, initializer=_worker_init)
    try:
        with _sigint_ignored():  # the workers start during submit and inherit the ignored SIGINT
            futures = [pool.submit(_worker_run, (*t, out)) for t in todo]
        for future in as_completed(futures):
            yield future.result()
    except BrokenProcessPool:
        _terminate(pool, before)
        raise BenchmarkError("a worker process died (killed or out of memory); finished configs are kept: "
                             "rerun the same command with --resume") from None
    except BaseException:  # Ctrl-C, a failed task, or the consumer stopped early
        _terminate(pool, before)
        raise
    pool.shutdown(wait=True)


@contextmanager
def _sigint_ignored() -> Iterator[None]:
    """Ignore SIGINT in this block (main thread only): processes started here inherit the ignored signal, so a
    Ctrl-C, sent to the whole process group, interrupts the main process but never a starting worker."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


def _terminate(pool: ProcessPoolExecutor, before: set) -> None:
    """Stop a pool now: cancel what has not started and terminate the workers (no tracebacks from them).

    A broken pool may already have dropped its process table, and its manager thread may still be starting a
    replacement, so every child process started since ``before`` (the children that existed when the pool was
    made) counts as one of its workers, until none is left (at most ~5 s)."""
    pool.shutdown(wait=False, cancel_futures=True)
    deadline = time.monotonic() + 5.0
    while time.monotonic() < deadline:
        workers = [c for c in mp.active_children() if c not in before]  # also reaps the finished ones
        if not workers:
            return
        for proc in workers:
            if proc.is_alive():
                proc.terminate()
        for proc in workers:
            proc.join(timeout=max(0.0, deadline - time.monotonic()))


# ---------------------------------------------------------------------------- selection subsets
# Checkpoints (training) and reward weights (tuning) are chosen on these configs, never on what the README
# reports: forces, directions, speeds and broken actuators all off the paper's grid (and right-leg failures,
# where the paper breaks the left leg), with seeds of their own (training's below, tuning's in hyperparams/tune.yml).
# The two subsets do not overlap.
TRAIN_SELECTION_SEED = 10_000


def selection_subset(purpose: str) -> list[Config]:
    """The fixed configs that ``train`` evaluates checkpoints on, or ``tune`` scores trials on."""
    if purpose == "train":
        return (
            configs("stance-push", Grid(forces=(450.0, 650.0), directions=(22.5, 112.5, 202.5, 292.5), bodies=("torso",)))
            + configs("walk-push", Grid(directions=(22.5, 202.5), bodies=("torso",), speeds=(0.25, 0.55)))
            + configs("walk-break", Grid(broken=("right_knee", "right_hip_pitch"), speeds=(0.25, 0.55)))
        )
    if purpose == "tune":
        return (
            configs("stance-push", Grid(forces=(400.0, 700.0), directions=(67.5, 157.5, 247.5, 337.5), bodies=("head",)))
            + configs("walk-push", Grid(directions=(67.5, 292.5), bodies=("pelvis",), speeds=(0.3, 0.6)))
            + configs("walk-break", Grid(broken=("right_ankle_pitch", "right_hip_roll", "right_hip_yaw"), speeds=(0.3,)))
        )
    raise BenchmarkError(f"unknown selection subset '{purpose}'; accepted: train, tune")


def subset_metrics(
    configs: Sequence[Config], algorithms: Sequence[AlgorithmSpec], n_rollouts: int, seed: int,
) -> dict[str, dict[str, float]]:
    """Per algorithm: the mean over ``configs`` of the object-averaged upper means, and the fall rate; in this
    process (paired rollouts, as in :func:`evaluate`)."""
    world = World()
    per = [run_config(cfg, algorithms, n_rollouts, seed, world=world) for cfg in configs]
    out = {}
    for a in algorithms:
        res = [r[a.label] for r in per]
        out[a.label] = {m: float(np.mean([r[m].mean() for r in res])) for m in METRICS}
        out[a.label]["fall_rate"] = float(np.mean(np.concatenate([r["fell"] for r in res])))
    return out


def scripted_reference(configs: Sequence[Config], n_rollouts: int, seed: int) -> dict[str, float]:
    """The best scripted controller per metric (the lower of DPC and the crouch) on ``configs``: the bar a
    learned policy is selected against."""
    both = subset_metrics(configs, [AlgorithmSpec("dpc"), AlgorithmSpec("crouch")], n_rollouts, seed)
    return {m: min(both["dpc"][m], both["crouch"][m]) for m in METRICS}


# ---------------------------------------------------------------------------- summaries
def hands_first_rate(critical_touch: np.ndarray, hand_touch: np.ndarray) -> float:
    """Share of rollouts that touch the floor with a wrist/hand before (or without) torso, head or pelvis,
    among the rollouts in which any of them touches; NaN if none does."""
    crit = np.where(np.isfinite(critical_touch), critical_touch, np.inf)
    hand = np.where(np.isfinite(hand_touch), hand_touch, np.inf)
    fell = np.isfinite(crit) | np.isfinite(hand)
    return float((hand[fell] < crit[fell]).mean()) if fell.any() else float("nan")


def object_names(world: World) -> dict[str, tuple[str, ...]]:
    bodies = world.body_names
    return {"contact_force": bodies, "contact_force_floor": bodies, "contact_force_self": bodies,
            "motion_energy": bodies, "actuation_impulse": JOINT_NAMES}


def write_summary(out: Path, configs: Sequence[Config], algorithms: Sequence[str],
                  learned: Sequence[str] = ()) -> dict:
    """summary.json and metrics.csv from every result in ``out`` that belongs to ``configs``.

    Each entry carries ``<metric>_ci95`` for the headline metrics; each ``learned`` algorithm's entry also has
    ``paired``: {other algorithm: {metric: :func:`paired_comparison`}} on the configs both were run on.
    """
    world = World()
    names = object_names(world)
    critical = world.critical_ids
    factor_keys = ["force", "direction", "body", "speed", "broken"]
    if any(not c.shift.nominal for c in configs):  # robustness runs: the robot's physics as factors too
        factor_keys += ["shift", "friction", "torso_mass_offset", "gain_scale", "latency_ms", "motor_strength"]
    summary: dict[str, dict[str, dict]] = {}
    rows, config_rows = [], []
    for cfg in configs:
        for alg in algorithms:
            res = load_result(out, cfg, alg)
            if res is None:
                continue
            summary.setdefault(cfg.group, {}).setdefault(alg, {"_configs": {}})["_configs"][cfg.id] = res
            factors = cfg.factors()
            config_rows.append({"scenario": cfg.scenario, "config": cfg.id, "algorithm": alg,
                                **{m: f"{res[m].mean():.6g}" for m in METRICS + EXTRA_METRICS},
                                "fall_rate": f"{res['fell'].mean():.4g}",
                                "inverted_rate": f"{res['inverted'].mean():.4g}" if "inverted" in res else "",
                                "critical_contact_force": f"{res['contact_force'][critical].mean():.6g}",
                                "hands_first_rate": (f"{hands_first_rate(res['critical_touch_time'], res['hand_touch_time']):.4g}"
                                                     if "hand_touch_time" in res else ""),
                                "achieved_speed": f"{res['achieved_speed'].mean():.4g}",
                                **{k: factors[k] for k in factor_keys}})
            for metric in METRICS + EXTRA_METRICS:
                for obj, value in zip(names[metric], res[metric]):
                    rows.append({"scenario": cfg.scenario, "config": cfg.id, "algorithm": alg, "object": obj,
                                 "metric": metric, "upper_mean": f"{value:.6g}",
                                 **{k: factors[k] for k in factor_keys}})
    for algs in summary.values():
        per_config = {alg: {c: {m: r[m].mean() for m in METRICS} for c, r in e["_configs"].items()}
                      for alg, e in algs.items()}
        for alg, entry in algs.items():
            results = list(entry.pop("_configs").values())
            for metric in METRICS + EXTRA_METRICS:
                entry[metric] = float(np.mean([r[metric].mean() for r in results]))
            for metric in METRICS:
                entry[f"{metric}_ci95"] = bootstrap_ci([r[metric].mean() for r in results])
            if alg in learned:
                entry["paired"] = {}
                for other in algs:
                    common = [c for c in per_config[alg] if c in per_config[other]] if other != alg else []
                    if common:
                        entry["paired"][other] = {m: paired_comparison([per_config[alg][c][m] for c in common],
                                                                       [per_config[other][c][m] for c in common])
                                                  for m in METRICS}
            fell = np.concatenate([r["fell"] for r in results])
            entry["fall_rate"] = float(fell.mean())
            if all("inverted" in r for r in results):  # results written before the flag existed lack it
                entry["inverted_rate"] = float(np.concatenate([r["inverted"] for r in results]).mean())
            touch = np.concatenate([r["critical_touch_time"] for r in results])
            entry["critical_touch_time"] = float(np.nanmean(touch)) if np.isfinite(touch).any() else None
            if all("hand_touch_time" in r for r in results):
                entry["hands_first_rate"] = hands_first_rate(
                    touch, np.concatenate([r["hand_touch_time"] for r in results]))
            entry["critical_contact_force"] = float(np.mean([r["contact_force"][critical].mean() for r in results]))
            entry["unstable_rollouts"] = int(np.concatenate([r["unstable"] for r in results]).sum())
            trig = np.concatenate([r["trigger_time"] for r in results if "trigger_time" in r] or [np.zeros(0)])
            if trig.size and np.nanmax(np.nan_to_num(trig, nan=1.0)) > 0:  # detector-triggered
                entry["detected_rate"] = float(np.isfinite(trig).mean())
                entry["median_trigger_latency"] = float(np.nanmedian(trig)) if np.isfinite(trig).any() else None
            entry["achieved_speed"] = float(np.mean([r["achieved_speed"].mean() for r in results]))
            entry["n_configs"] = len(results)
            entry["n_rollouts"] = int(fell.size)
    # every file is written into a folder beside the others first, then each renamed into place, summary.json
    # last: a write that fails (a full disk) leaves none of them, and the folder's old ones are gone already
    # (clear_leftovers), so no report reads a cut metrics.csv or a summary of another state of the folder
    tmp = out / SUMMARY_TMP
    try:
        shutil.rmtree(tmp, ignore_errors=True)
        tmp.mkdir()
        with open(tmp / "metrics.csv", "w", newline="") as f:
            fields = ["scenario", "config", "algorithm", "object", "metric", "upper_mean", *factor_keys]
            writer = csv.DictWriter(f, fieldnames=fields)
            writer.writeheader()
            writer.writerows(rows)
        if config_rows:
            with open(tmp / "configs.csv", "w", newline="") as f:
                writer = csv.DictWriter(f, fieldnames=list(config_rows[0]))
                writer.writeheader()
                writer.writerows(config_rows)
            write_views(tmp, config_rows, learned)  # cells.csv and directions.csv
        (tmp / "summary.json").write_text(json.dumps(summary, indent=1, sort_keys=True))
        for name in SUMMARY_FILES:
            if (tmp / name).is_file():
                os.replace(tmp / name, out / name)
            else:
                (out / name).unlink(missing_ok=True)  # no rows of it now: no older file of it stays beside
        tmp.rmdir()
    except OSError as exc:
        shutil.rmtree(tmp, ignore_errors=True)
        failed = Path(exc.filename).name if getattr(exc, "filename", None) else "summary.json"
        raise disk_error(out, out / failed, exc) from None
    return summary


# ---------------------------------------------------------------------------- run times
# Long commands say how long they will take before they start: from the rate the same kind of work last ran at on
# this machine (a record per setup, in the file G1FALL_RATES_FILE names, if any), then from the rate measured as
# they go.
RATES_VERSION = 1


def duration(seconds: float) -> str:
    """A run time as people read it: "42 s", "6.3 min", "4 h 05 min"; "?" when unknown."""
    if not np.isfinite(seconds) or seconds < 0:
        return "?"
    if seconds < 90:
        return f"{seconds:.0f} s"
    if seconds < 3600:
        return f"{seconds / 60:.1f} min"
    minutes = round(seconds / 60)
    return f"{minutes // 60} h {minutes % 60:02d} min"


def rates_file() -> Path | None:
    """Where measured rates are kept: the file ``$G1FALL_RATES_FILE`` names, and none when it is unset (a command
    writes nothing outside the paths its user named; the estimates then start from the documented rates)."""
    named = os.environ.get("G1FALL_RATES_FILE")
    return Path(named) if named else None


def _rate_key(kind: str, setup: dict) -> str:
    return json.dumps({"kind": kind, "cpus": os.cpu_count(), **setup}, sort_keys=True, default=str)


def _read_rates() -> dict:
    path = rates_file()
    if path is None:
        return {}
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError):
        return {}
    return data if isinstance(data, dict) and data.get("version") == RATES_VERSION else {}


def recorded_rate(kind: str, setup: dict) -> dict | None:
    """The figures last recorded for ``kind`` of work with this ``setup`` on this machine (same core count), with
    ``when`` (ISO date); None if none."""
    entry = _read_rates().get("rates", {}).get(_rate_key(kind, setup))
    return entry if isinstance(entry, dict) else None


def record_rate(kind: str, setup: dict, **figures: float) -> None:
    """Keep measured ``figures`` for ``kind`` with ``setup``. Best effort: a cache folder that cannot be written
    only costs the next run its first estimate."""
    path = rates_file()
    if path is None:
        return
    data = _read_rates() or {"version": RATES_VERSION, "rates": {}}
    data["rates"][_rate_key(kind, setup)] = {**figures, "when": time.strftime("%Y-%m-%d")}
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(f"{path.name}.{os.getpid()}.tmp")
        tmp.write_text(json.dumps(data, indent=1, sort_keys=True))
        os.replace(tmp, path)
    except OSError:
        pass

