"""``g1fall tune``: Optuna searches the reward weights against the benchmark's damage metrics.

Each trial trains with its sampled weights for ``timesteps_per_trial`` steps, then evaluates the deployment
policy on a fixed tuning subset of all three scenarios (seed distinct from evaluation seeds) and reports
contact force, motion energy and actuation impulse divided by the best scripted controller's (DPC or the
crouch, per metric) on the same rollouts (1.0 = as good as the better of the two). ``--objective multi``
minimises the three with multi-objective TPE; ``--objective scalar`` (the default) minimises
mean(CF, E) + 0.1·ln(AI) (:func:`scalar_score`) with TPE, evaluating every ``report_every`` steps, and
prunes on one of those evaluations where the space file sets ``prune_at``.

Storage: SQLite in the log folder by default; a PostgreSQL URL (RDB with heartbeats, so a killed worker's
trial is failed and retried) or a journal file for several machines. The study continues when the same
command is run again; ``--trials N`` runs until the study holds N finished (complete or pruned) trials.
"""

from __future__ import annotations

import csv
import json
import logging
import math
import multiprocessing as mp
import os
import re
import shutil
import socket
import tempfile
import time
import uuid
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import optuna
import torch
from optuna.storages import JournalStorage, RDBStorage, RetryHeartbeatStaleTrialCallback
from optuna.storages.journal import JournalFileBackend
from stable_baselines3.common.callbacks import BaseCallback

from g1fall.bench import benchmark, cluster
from g1fall.bench.benchmark import AlgorithmSpec, duration, record_rate, recorded_rate, selection_subset
from g1fall.contract import Actuation
from g1fall.learn import config as config_mod
from g1fall.learn import rewards
from g1fall.learn.config import TrainConfig
from g1fall.learn.export import export, policy_of_model
from g1fall.learn.runs import write_atomic
from g1fall.learn.train import speed_setup, train, trained_steps
from g1fall.learn.vec_env import pid_alive
from g1fall.sim.assets import HYPERPARAMS_DIR, read_yaml

OBJECTIVES = ("scalar", "multi")
DEFAULT_SPACE = HYPERPARAMS_DIR / "tune.yml"
AI_WEIGHT = 0.1  # actuation impulse in the scalar objective, on its log ratio: a stretch target, see the README
SCORE = f"mean(CF, E) + {AI_WEIGHT} ln(AI), each / the best scripted controller"  # recorded in every study
SPACE_KEYS = {"reward_weights", "ppo", "timesteps_per_trial", "n_envs", "eval_rollouts", "report_every", "seed",
              "max_configs", "confirm_top", "confirm_seeds", "prune_at"}


class TuneError(ValueError):
    """Bad tuning input; one-line message."""


def mask_url(url: str) -> str:
    """The storage URL with any password replaced by ***."""
    return re.sub(r"(://[^:/@]*:).*@", r"\1***@", url)  # greedy: a password may itself hold '@'


# ---------------------------------------------------------------------------- search space
@dataclass
class Space:
    reward_weights: dict[str, tuple[float, float]]
    ppo: dict[str, tuple[float, float]] = field(default_factory=dict)
    timesteps_per_trial: int = 500_000
    n_envs: int = 16  # x hyperparams/ppo.yml's n_steps 256 = its 4096 samples per update
    eval_rollouts: int = 2
    report_every: int = 100_000
    seed: int = 777  # the tuning subset's seed: not the evaluation default (0) nor training's eval (10000)
    max_configs: int = 0  # use only the first N configs of the tuning subset (0: all 15); for quick checks
    # the step of the one pruning check (:class:`MedianAt`); 0: no pruning. Off by default: in the project's
    # study no evaluation before 400k steps ranked the final scores (README, "Tuning")
    prune_at: int = 0
    # a finished study rescores its best complete trials at other subset seeds (:func:`confirm`): one seed's
    # score is as noisy as the spread between trials, and the best at one seed is partly its luck
    confirm_top: int = 5
    confirm_seeds: tuple[int, ...] = (778, 779, 780)


def _number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


MAX_SEED = 2**32 - 1  # numpy's seed range; the command line's --seed is bounded so too
# the integer settings of a space file: key -> (smallest, largest) accepted value
SPACE_INTS = {"timesteps_per_trial": (1, config_mod.MAX_TIMESTEPS), "n_envs": (1, config_mod.MAX_ENVS),
              "eval_rollouts": (1, config_mod.MAX_EVAL_ROLLOUTS), "report_every": (1, config_mod.MAX_TIMESTEPS),
              "seed": (0, MAX_SEED), "max_configs": (0, 1000), "confirm_top": (0, 1000),
              "prune_at": (0, config_mod.MAX_TIMESTEPS)}
PPO_INTS = {name for name, kind in config_mod.SCHEMA["ppo"].items() if kind is int}  # sampled as integers


def load_space(path: Path | None = None) -> Space:
    """The search space of ``path`` (default: hyperparams/tune.yml); :class:`TuneError` (one line) for a file
    that is not valid YAML, not a mapping, or holds unknown keys or values of the wrong type or range."""
    path = Path(path) if path else DEFAULT_SPACE
    data = read_yaml(path, "search space file", TuneError) or {}
    if not isinstance(data, dict):
        raise TuneError(f"{path}: expected a mapping with keys {', '.join(sorted(SPACE_KEYS))}, got "
                        f"{type(data).__name__}")
    for key in data:
        if key not in SPACE_KEYS:
            raise TuneError(f"unknown key '{key}' in {path}; accepted: {', '.join(sorted(SPACE_KEYS))}")
    for key in ("reward_weights", "ppo"):
        if not isinstance(data.get(key) or {}, dict):
            raise TuneError(f"{key} in {path}: expected a mapping of name: [low, high], got {data[key]!r}")
    weights = {}
    for name, rng in (data.get("reward_weights") or {}).items():
        if name not in rewards.TERMS:
            raise TuneError(f"unknown reward term '{name}' in {path}; accepted: {', '.join(rewards.TERMS)}")
        ok = isinstance(rng, list) and len(rng) == 2 and all(_number(v) for v in rng)
        if not ok or rng[0] * rng[1] <= 0 or rng[0] == rng[1]:
            raise TuneError(f"reward_weights.{name}: expected [low, high] of one sign, nonzero, got {rng!r}")
        weights[name] = (float(min(rng)), float(max(rng)))
    ppo = {}
    for name, rng in (data.get("ppo") or {}).items():
        if name not in config_mod.SCHEMA["ppo"]:
            raise TuneError(f"unknown PPO parameter '{name}' in {path}; accepted: {', '.join(config_mod.SCHEMA['ppo'])}")
        if not (isinstance(rng, list) and len(rng) == 2 and all(_number(v) for v in rng) and rng[0] <= rng[1]):
            raise TuneError(f"ppo.{name}: expected [low, high] of finite numbers, low <= high, got {rng!r}")
        if name in PPO_INTS and not all(isinstance(v, int) for v in rng):
            raise TuneError(f"bad ppo.{name} {rng!r} in {path}; accepted: [low, high] of integers (PPO's {name} "
                            "is a count)")
        for v in rng:  # every value a trial may draw is one PPO accepts: checked here, not by a failed trial
            if (accepted := config_mod.out_of_range(f"ppo.{name}", v)) is not None:
                raise TuneError(f"bad ppo.{name} {rng!r} in {path}: {v!r} is out of range; accepted: {accepted}")
        ppo[name] = (rng[0], rng[1]) if name in PPO_INTS else (float(rng[0]), float(rng[1]))
    for key, (least, most) in SPACE_INTS.items():
        if key in data and not (isinstance(data[key], int) and not isinstance(data[key], bool)
                                and least <= data[key] <= most):
            raise TuneError(f"bad {key} {data[key]!r} in {path}; accepted: an integer {least}..{most:,}")
    rest = {k: data[k] for k in SPACE_KEYS - {"reward_weights", "ppo", "confirm_seeds"} if k in data}
    if "confirm_seeds" in data:
        seeds = data["confirm_seeds"]
        ok = isinstance(seeds, list) and len(seeds) <= 1000 and all(
            isinstance(v, int) and not isinstance(v, bool) and 0 <= v <= MAX_SEED for v in seeds)
        if not ok or len(set(seeds)) != len(seeds) or data.get("seed", Space.seed) in seeds:
            raise TuneError(f"bad confirm_seeds {seeds!r} in {path}; accepted: a list of distinct integers >= 0, "
                            f"without the subset's seed (at most 1000, each <= {MAX_SEED})")
        rest["confirm_seeds"] = tuple(seeds)
    return Space(reward_weights=weights, ppo=ppo, **rest)


def sample(trial: optuna.Trial, space: Space, tune_ppo: bool) -> tuple[dict[str, float], dict[str, float]]:
    """Reward weights log-uniform in their range (sign kept) and, with ``tune_ppo``, PPO parameters."""
    weights = {}
    for name, (lo, hi) in space.reward_weights.items():
        sign = -1.0 if hi < 0 else 1.0
        a, b = sorted((abs(lo), abs(hi)))
        weights[name] = sign * trial.suggest_float(f"w_{name}", a, b, log=True)
    ppo: dict[str, float] = {}
    if tune_ppo:
        for name, (lo, hi) in space.ppo.items():
            log = lo > 0 and hi / lo >= 10
            suggest = trial.suggest_int if name in PPO_INTS else trial.suggest_float
            ppo[name] = suggest(f"ppo_{name}", lo, hi, log=log)
    return weights, ppo


# ---------------------------------------------------------------------------- evaluation
def tune_subset(space: Space) -> list:
    """The configs trials are scored on: the tuning selection subset (off the README's grids; disjoint from
    training's checkpoint subset), its first ``space.max_configs`` with that set."""
    return selection_subset("tune")[: space.max_configs or None]


def subset_setup(space: Space) -> dict:
    """What one evaluation of the tuning subset costs depends on: the key its measured time is kept under."""
    return {"configs": len(tune_subset(space)), "eval_rollouts": space.eval_rollouts}


def subset_metrics(policy, algorithm: str, space: Space) -> dict[str, float]:
    t0 = time.monotonic()
    out = benchmark.subset_metrics(tune_subset(space), [AlgorithmSpec(algorithm, policy or "")], space.eval_rollouts,
                                   space.seed)[algorithm]
    record_rate("tune-subset", subset_setup(space), seconds=round(time.monotonic() - t0, 2))  # run time estimates
    return out


# a DPC reference can be exactly 0 on a small subset (under the 0.1 s half-sine push DPC's joints never reach
# their limits in the weakest stance pushes: actuation impulse 0); below these floors it is floored
REFERENCE_FLOOR = {"contact_force": 1.0, "motion_energy": 0.01, "actuation_impulse": 0.001}


def normalise(metrics: dict[str, float], reference: dict[str, float]) -> dict[str, float]:
    return {m: metrics[m] / max(reference[m], REFERENCE_FLOOR.get(m, 0.0)) for m in reference}


def scalar_score(n: dict[str, float]) -> float:
    """mean(CF, E) + AI_WEIGHT · ln(AI), each relative to the best scripted controller.

    The scripted controllers barely move a joint into its last 5 %, so a learned policy's actuation-impulse ratio
    is large (6.0–7.0 for the shipped policy on the tuning subset at four subset seeds) and noisy: taken linearly
    it was 0.65 of a score of 1.64 and most of its spread (sd 0.039 over the four seeds, against 0.011 for
    mean(CF, E); ``benchmarks/probes/tune_noise.py``). On the log (sd 0.006) it still rewards halving AI (−0.069, like 7 %
    less CF and E) without outweighing them.
    """
    return (n["contact_force"] + n["motion_energy"]) / 2 + AI_WEIGHT * math.log(max(n["actuation_impulse"], 1e-9))


class TrialCallback(BaseCallback):
    """Records the weights the envs really use, and reports an intermediate score every ``report_every`` steps
    (the trial's curve, which ``benchmarks/probes/pruner_check.py`` reads, and the pruner's input where one is set)."""

    def __init__(self, trial: optuna.Trial, reference: dict, space: Space, prune: bool, actuation: Actuation,
                 first_rate: Callable[[float], None] | None = None):
        super().__init__()
        self.trial, self.reference, self.space, self.prune = trial, reference, space, prune
        self.actuation = actuation
        self.first_rate = first_rate  # gets the env steps/s of the first rollout and its update
        self._last = 0
        self._t0 = time.monotonic()

    def _on_rollout_start(self) -> None:
        if self.first_rate is not None and self.num_timesteps > 0:
            self.first_rate(self.num_timesteps / max(time.monotonic() - self._t0, 1e-9))
            self.first_rate = None

    def _on_training_start(self) -> None:
        self._t0 = time.monotonic()
        used = [c.reward_weights for c in self.training_env.get_attr("cfg")]
        self.trial.set_user_attr("env_reward_weights", used[0])

    def _on_step(self) -> bool:
        if not self.prune or self.num_timesteps - self._last < self.space.report_every:
            return True
        self._last = self.num_timesteps
        score = scalar_score(normalise(current_metrics(self.model, self.actuation, self.space), self.reference))
        if not math.isfinite(score):
            raise optuna.TrialPruned(f"non-finite score at {self.num_timesteps} steps")
        self.trial.report(score, self.num_timesteps)
        if self.trial.should_prune():
            raise optuna.TrialPruned(f"pruned at {self.num_timesteps} steps (score {score:.3f})")
        return True


def current_metrics(model, actuation: Actuation, space: Space) -> dict[str, float]:
    return subset_metrics(policy_of_model(model, actuation), "ours", space)


# ---------------------------------------------------------------------------- the study
# a study's name is a folder name (LOG_DIR/tune/NAME) and a key in a shared storage: letters, digits, '_', '.', '-',
# starting with a letter or digit (no '..', no '/', never empty), short enough for any file system
STUDY_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]{0,99}")


def check_study_name(name: str) -> None:
    """TuneError (one line) for a study name outside :data:`STUDY_NAME`."""
    if not isinstance(name, str) or not STUDY_NAME.fullmatch(name):
        raise TuneError(f"bad --study-name {name!r}; accepted: 1 to 100 letters, digits, '_', '.' or '-', the first "
                        "a letter or digit")


SHARED_STORAGES = ("postgresql", "mysql", "journal:")  # storages several processes (machines) share


@dataclass
class TuneSettings:
    study_name: str
    log_dir: Path
    base_cfg: TrainConfig
    space: Space
    objective: str = "scalar"
    trials: int = 50
    storage: str | None = None
    n_jobs: int = 1
    seed: int = 0
    tune_ppo: bool = False
    timesteps_per_trial: int | None = None
    folder: Path | None = None  # the study folder itself (the command line's --log-dir); None: LOG_DIR/tune/STUDY
    ray: str | None = None  # the address of a Ray cluster (g1fall.bench.cluster): the workers run as its tasks
    cpus_per_trial: int = 1  # with ray: the CPUs Ray gives each trial, which its training's env processes use

    def __post_init__(self) -> None:
        check_study_name(self.study_name)
        if self.ray is not None and self.ray != cluster.LOCAL and not (self.storage or "").startswith(
                SHARED_STORAGES):
            raise TuneError(f"--ray {self.ray} needs a storage every node reaches, not the SQLite file of this "
                            "machine; accepted: --storage postgresql://USER:PASSWORD@HOST/DB, or journal:FILE on a "
                            "disk every node mounts")
        if not 1 <= self.cpus_per_trial <= config_mod.MAX_ENVS:
            raise TuneError(f"bad --cpus-per-trial {self.cpus_per_trial}; accepted: an integer 1..{config_mod.MAX_ENVS}")
        steps = self.space.ppo.get("n_steps", (0, 0))[1] if self.tune_ppo else 0  # the largest a trial may draw
        try:
            config_mod.check_rollout(self.space.n_envs, max(steps, self.base_cfg.ppo.n_steps),
                                     "n_envs of the space x ppo.n_steps")
        except config_mod.ConfigError as exc:
            raise TuneError(str(exc)) from None

    @property
    def study_dir(self) -> Path:
        return self.folder if self.folder is not None else self.log_dir / "tune" / self.study_name

    @property
    def steps_per_trial(self) -> int:
        """The env steps a trial trains: whole rollouts of the space's n_envs × the base's ppo.n_steps."""
        return trained_steps(self.timesteps_per_trial or self.space.timesteps_per_trial, self.rollout)

    @property
    def rollout(self) -> int:
        return self.space.n_envs * self.base_cfg.ppo.n_steps

    @property
    def storage_url(self) -> str:
        return self.storage or f"sqlite:///{(self.study_dir / 'study.db').resolve()}"

    @property
    def shared_url(self) -> str:
        """:attr:`storage_url` as another process names it wherever it starts: a journal file by its absolute path."""
        url = self.storage_url
        return f"journal:{Path(url.removeprefix('journal:')).resolve()}" if url.startswith("journal:") else url


def check_storage(url: str) -> None:
    """TuneError (one line) for a storage that is neither a database URL nor ``journal:FILE``."""
    if not url.startswith(("postgresql", "mysql", "sqlite", "journal:")):
        raise TuneError(f"bad --storage '{mask_url(url)}'; accepted: postgresql://USER:PASSWORD@HOST/DB, "
                        "sqlite:///FILE.db or journal:FILE")


def make_storage(url: str):
    """RDB storage (heartbeats + retry of dead workers' trials) or a journal file; TuneError if unreachable."""
    try:
        if url.startswith(("postgresql", "mysql", "sqlite")):
            kwargs = {"connect_args": {"timeout": 60}} if url.startswith("sqlite") else {"pool_pre_ping": True}
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
                # a worker that stops beating for 180 s is dead: its trial is failed and requeued once
                return RDBStorage(url, engine_kwargs=kwargs, heartbeat_interval=60, grace_period=180,
                                  heartbeat_stale_trial_callback=RetryHeartbeatStaleTrialCallback(max_retry=1))
        check_storage(url)
        path = url.removeprefix("journal:")
        return JournalStorage(JournalFileBackend(path))
    except TuneError:
        raise
    except Exception as exc:  # sqlalchemy / driver errors: unreachable server, bad URL, missing driver
        first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise TuneError(f"cannot open storage '{mask_url(url)}': {mask_url(first)[:200]}") from None


LIVE = (optuna.trial.TrialState.COMPLETE, optuna.trial.TrialState.PRUNED, optuna.trial.TrialState.RUNNING,
        optuna.trial.TrialState.WAITING)
FINISHED = (optuna.trial.TrialState.COMPLETE, optuna.trial.TrialState.PRUNED)
HOST = socket.gethostname()


class DuplicateTrial(RuntimeError):
    """The sampler drew parameters another live trial already has (two workers with the same stream)."""


class OverBudget(Exception):
    """The study already holds ``--trials`` live trials: this worker stops."""


# a worker stops after this many of its trials failed in a row (an exception in training or scoring, a trial
# "not run" as a duplicate aside): a cause that fails every trial would otherwise fail them for ever
MAX_FAILED_IN_A_ROW = 3
FAILED_EXIT = 3  # the exit code of a worker process that stopped so


class TooManyFailures(TuneError):
    """:data:`MAX_FAILED_IN_A_ROW` trials failed in a row; the message is one line."""


def failed_for_real(trial: optuna.trial.FrozenTrial) -> bool:
    """A trial that failed while it ran (not one refused before it ran: a duplicate, or over the budget)."""
    return (trial.state == optuna.trial.TrialState.FAIL
            and not str(trial.user_attrs.get("reason", "")).startswith("not run"))


def failures_line(study: optuna.Study, n: int) -> str:
    """The one line of a study stopped after ``n`` failed trials in a row: the last one's error."""
    failed = [t for t in study.get_trials(deepcopy=False) if failed_for_real(t)]
    last = failed[-1] if failed else None
    why = str(last.user_attrs.get("reason", "")) if last is not None else ""
    return (f"study '{study.study_name}' stopped: {n} trials in a row failed, the last (trial "
            f"{last.number if last is not None else '?'}) with {why or 'no reason recorded'}; finished trials are "
            "kept: fix the cause (the log above shows each trial's error) and rerun the command")


def sampler_seed(seed: int, n_trials: int, worker: int) -> int:
    """The sampler's seed for a worker that joins a study holding ``n_trials`` trials: a rerun, a second worker
    and a second process each get their own stream (a seeded sampler otherwise replays trial 0's draws)."""
    return int(np.random.SeedSequence([seed, n_trials, worker]).generate_state(1)[0])


def make_sampler(seed: int) -> optuna.samplers.BaseSampler:
    return optuna.samplers.TPESampler(seed=seed, multivariate=True, n_startup_trials=10)


class MedianAt(optuna.pruners.BasePruner):
    """One check, at the first evaluation at or after step ``at``: prune when the trial's value there is worse
    than the median of the complete trials' values at that step (with at least ``n_startup_trials`` of them).

    Unlike Optuna's ``MedianPruner`` it compares the current value, not the trial's best so far: scores on the
    tuning subset get worse from 100k to 500k steps as the policy leaves its crouch prior, so a best-so-far
    rule would judge every trial by its first evaluation, which does not rank the final scores."""

    def __init__(self, at: int, n_startup_trials: int = 5):
        self.at, self.n_startup_trials = at, n_startup_trials

    def prune(self, study: optuna.Study, trial: optuna.trial.FrozenTrial) -> bool:
        step = trial.last_step
        if step is None or step < self.at or any(self.at <= s < step for s in trial.intermediate_values):
            return False  # before the check, or after it
        done = study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.COMPLETE,))
        values = [t.intermediate_values[step] for t in done if step in t.intermediate_values]
        if len(values) < self.n_startup_trials:
            return False
        value = trial.intermediate_values[step]
        return not math.isfinite(value) or value > float(np.median(values))


def make_pruner(s: TuneSettings) -> optuna.pruners.BasePruner:
    return MedianAt(s.space.prune_at) if s.objective == "scalar" and s.space.prune_at else optuna.pruners.NopPruner()


def create_study(s: TuneSettings) -> optuna.Study:
    s.study_dir.mkdir(parents=True, exist_ok=True)
    storage = make_storage(s.storage_url)
    kwargs = {"directions": ["minimize"] * 3} if s.objective == "multi" else {"direction": "minimize"}
    pruner = make_pruner(s)
    try:
        study = optuna.create_study(study_name=s.study_name, storage=storage, sampler=make_sampler(s.seed),
                                    pruner=pruner, load_if_exists=True, **kwargs)
    except ValueError as exc:  # e.g. a scalar study reopened as multi-objective
        raise TuneError(f"study '{s.study_name}': {exc}") from None
    if len(study.directions) != (3 if s.objective == "multi" else 1):
        other = "scalar" if len(study.directions) == 1 else "multi"
        raise TuneError(f"study '{s.study_name}' is a --objective {other} study; accepted: --objective {other} "
                        "for it, or a new --study-name")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
        study.set_metric_names(["contact_force", "motion_energy", "actuation_impulse"] if s.objective == "multi"
                               else ["score"])
    check_settings(study, s)
    return study


def study_settings(s: TuneSettings) -> dict:
    """What a trial's score depends on; a study refuses to continue under other settings (no mixed trials)."""
    base = {k: v for k, v in s.base_cfg.to_dict().items() if k not in ("n_timesteps", "train")}
    space = {"reward_weights": s.space.reward_weights, **({"ppo": s.space.ppo} if s.tune_ppo else {})}
    out = {"selection": [c.id for c in tune_subset(s.space)],
           "selection_seed": s.space.seed, "eval_rollouts": s.space.eval_rollouts, "n_envs": s.space.n_envs,
           "timesteps_per_trial": s.timesteps_per_trial or s.space.timesteps_per_trial, "space": space, "base": base,
           "score": SCORE}
    return json.loads(json.dumps(out))  # tuples -> lists, as the storage returns them


def without_new_defaults(mine: dict, stored: dict, default: dict) -> dict:
    """``mine`` without the keys that ``stored`` lacks and whose value is ``default``'s: a setting added to g1fall
    after a study began, left at its default, does not change what a trial does (a study spans sessions)."""
    out = {}
    for key, value in mine.items():
        if key not in stored:
            if key in default and default[key] == value:
                continue
            out[key] = value
        elif isinstance(value, dict) and isinstance(stored[key], dict):
            out[key] = without_new_defaults(value, stored[key], default.get(key, {}))
        else:
            out[key] = value
    return out


def check_settings(study: optuna.Study, s: TuneSettings) -> None:
    mine = study_settings(s)
    stored = study.user_attrs.get("settings")
    if stored is not None and stored != mine and isinstance(stored.get("base"), dict):
        default = json.loads(json.dumps(TrainConfig().to_dict()))
        mine = {**mine, "base": without_new_defaults(mine["base"], stored["base"], default)}
    if stored is None:
        if study.trials:
            raise TuneError(f"study '{s.study_name}' holds {len(study.trials)} trials run before g1fall recorded a "
                            "study's settings; accepted: a new --study-name")
        study.set_user_attr("settings", mine)
    elif stored != mine:
        differ = ", ".join(k for k in mine if stored.get(k) != mine[k]) or "settings"
        raise TuneError(f"study '{s.study_name}' was run with other {differ}; accepted: the same search space, "
                        "hyperparams and --timesteps-per-trial as before, or a new --study-name")


def scripted_reference(study: optuna.Study, space: Space) -> dict[str, float]:
    """The best scripted controller (DPC or the crouch, per metric) on the tuning subset, once per study."""
    ref = study.user_attrs.get("scripted_reference")
    if ref is None:
        t0 = time.monotonic()
        ref = benchmark.scripted_reference(tune_subset(space), space.eval_rollouts, space.seed)
        if recorded_rate("tune-subset", subset_setup(space)) is None:  # a first guess at one scoring: two algorithms
            record_rate("tune-subset", subset_setup(space), seconds=round((time.monotonic() - t0) / 2, 2))
        study.set_user_attr("scripted_reference", ref)
    return ref


def recover_dead_trials(study: optuna.Study) -> list[int]:
    """Fail the RUNNING trials whose process on this machine is gone (kill -9, a crash) and queue their
    parameters once more; returns their numbers. Other machines' trials are left to the heartbeat."""
    dead = []
    for t in study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.RUNNING,)):
        pid = t.user_attrs.get("pid")
        if t.user_attrs.get("host") != HOST or not pid or pid == os.getpid() or pid_alive(pid):
            continue
        fail_and_requeue(study, t)
        dead.append(t.number)
    return dead


def fail_and_requeue(study: optuna.Study, t: optuna.trial.FrozenTrial, requeue: bool = True,
                     reason: str | None = None) -> None:
    """End another process's RUNNING trial as failed and (with ``requeue``, once per trial) queue its parameters
    again; the storage API is the only way to (Optuna's heartbeat does the same)."""
    if reason is not None:
        study._storage.set_trial_user_attr(t._trial_id, "reason", reason)
    study._storage.set_trial_state_values(t._trial_id, state=optuna.trial.TrialState.FAIL)
    if requeue and "retry_of" not in t.user_attrs:
        study.enqueue_trial(t.params, user_attrs={"retry_of": t.number}, skip_if_exists=False)


def recover_task_trials(study: optuna.Study, token: str, requeue: bool = True, reason: str | None = None) -> list[int]:
    """Fail the RUNNING trials of the Ray task ``token`` (which died, or was stopped), queueing their parameters
    again with ``requeue``; returns their numbers."""
    lost = [t for t in study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.RUNNING,))
            if t.user_attrs.get("ray_task") == token]
    for t in lost:
        fail_and_requeue(study, t, requeue, reason)
    return [t.number for t in lost]


def objective_fn(s: TuneSettings, reference: dict[str, float], announce: bool = False, token: str | None = None):
    """The trial function; with ``announce``, the first trial that runs prints the study's first measured
    estimate after its first rollout (a study with finished trials has its estimate from them). ``token``: the Ray
    task running it, recorded so that the driver can fail the trial of a task that died."""
    first = {"pending": announce}

    def objective(trial: optuna.Trial):
        ahead = [t for t in trial.study.get_trials(deepcopy=False, states=LIVE) if t.number < trial.number]
        if len(ahead) >= s.trials:
            trial.set_user_attr("reason", f"not run: the study already held {s.trials} trials")
            raise OverBudget()
        trial.set_user_attr("pid", os.getpid())
        trial.set_user_attr("host", HOST)
        if token is not None:
            trial.set_user_attr("ray_task", token)
        weights, ppo = sample(trial, s.space, s.tune_ppo)
        same = [t.number for t in trial.study.get_trials(deepcopy=False, states=LIVE)
                if t.number != trial.number and t.params == trial.params]
        if same:
            trial.study.sampler.reseed_rng()  # this worker shared another's stream: leave it
            trial.set_user_attr("reason", f"not run: the parameters of trial {same[0]}")
            raise DuplicateTrial(f"trial {trial.number} drew the parameters of trial {same[0]}")
        cfg = trial_config(with_trial(s.base_cfg, {**s.base_cfg.reward_weights, **weights}, ppo))
        if s.ray is not None and cfg.n_workers is None:  # the cores Ray gave the trial: its own and env processes
            cfg = replace(cfg, n_workers=max(1, s.cpus_per_trial - 1))
        trial.set_user_attr("reward_weights", cfg.reward_weights)
        steps = s.timesteps_per_trial or s.space.timesteps_per_trial
        rate = None
        if first["pending"] and not trial_durations(trial.study):
            first["pending"] = False
            rate = lambda steps_per_s: print(first_estimate(trial.number, steps_per_s, s), flush=True)  # noqa: E731
        cb = TrialCallback(trial, reference, s.space, prune=s.objective == "scalar", actuation=cfg.env.actuation,
                           first_rate=rate)
        try:
            run = train(cfg, s.study_dir / "runs", seed=s.seed + trial.number, timesteps=steps, n_envs=s.space.n_envs,
                        progress_bar=False, command=f"g1fall tune trial {trial.number}", extra_callbacks=[cb])
        except KeyboardInterrupt:
            trial.set_user_attr("reason", "interrupted (Ctrl-C)")  # trials.csv says why it failed
            raise
        trial.set_user_attr("run_dir", str(run))
        final = subset_metrics(export(run, run / "policy.onnx"), "ours", s.space)  # the file that would ship
        n = normalise(final, reference)
        if not all(math.isfinite(v) for v in n.values()):
            raise optuna.TrialPruned("non-finite metrics")
        for k, v in n.items():
            trial.set_user_attr(f"{k}_vs_scripted", v)
        trial.set_user_attr("score", scalar_score(n))
        if s.objective == "multi":
            return n["contact_force"], n["motion_energy"], n["actuation_impulse"]
        return scalar_score(n)

    def recorded(trial: optuna.Trial):
        """``objective``, with the error of a trial that fails as its reason (trials.csv, the stop's line)."""
        try:
            return objective(trial)
        except (optuna.TrialPruned, OverBudget, DuplicateTrial):
            raise
        except Exception as exc:
            text = str(exc).strip().splitlines()
            trial.set_user_attr("reason", f"{type(exc).__name__}: {text[0][:300] if text else ''}".rstrip(": "))
            raise

    return recorded


def with_trial(base: TrainConfig, reward_weights: dict[str, float], ppo: dict[str, float]) -> TrainConfig:
    """``base`` with a trial's reward weights and PPO parameters."""
    return replace(base, reward_weights=dict(reward_weights), ppo=replace(base.ppo, **ppo))


def finished(study: optuna.Study) -> int:
    return len(study.get_trials(deepcopy=False, states=FINISHED))


def state_counts(trials: list[optuna.trial.FrozenTrial]) -> dict[optuna.trial.TrialState, int]:
    """The number of trials in each state (every state, 0 where none): a study's standing for the command
    line and the README."""
    return {state: sum(t.state == state for t in trials) for state in optuna.trial.TrialState}


def trial_line(study: optuna.Study, trial: optuna.trial.FrozenTrial, total: int) -> str:
    """One line per ended trial, the progress of a study that runs for hours in a log: its state and score
    (a pruned trial: its last intermediate score and step), its minutes, the trials finished, the best."""
    state = trial.state.name.lower()
    if "score" in trial.user_attrs:
        ratios = "/".join(f"{trial.user_attrs.get(f'{k}_vs_scripted', math.nan):.3f}"
                          for k in ("contact_force", "motion_energy", "actuation_impulse"))
        what = f"score {trial.user_attrs['score']:.4f} (CF/E/AI vs scripted {ratios})"
    elif trial.intermediate_values:
        step = max(trial.intermediate_values)
        what = f"score {trial.intermediate_values[step]:.4f} at {step:,} steps"
    else:
        what = trial.user_attrs.get("reason", "no score")
    took = ""
    if trial.datetime_start and trial.datetime_complete:
        took = f" in {(trial.datetime_complete - trial.datetime_start).total_seconds() / 60:.1f} min"
    best = best_by_score(study)
    tail = f", best: trial {best.number} ({best.user_attrs['score']:.4f})" if best else ""
    return f"trial {trial.number} {state}: {what}{took}; {finished(study)} of {total} finished{tail}"


class QuietInterrupt(logging.Filter):
    """Ctrl-C fails the running trial, and Optuna logs that with the traceback of wherever training was; the
    command's one line ("interrupted: ...") says what happened. Other failures keep Optuna's line (the trial's
    parameters and error) without its traceback: the command's own line per trial and trials.csv's reason say the
    rest, and a study that runs for hours logs one line per event."""

    def __init__(self) -> None:
        super().__init__()
        self.interrupted: set[str] = set()

    def filter(self, record: logging.LogRecord) -> bool:
        m = re.match(r"Trial (\d+) failed with", record.getMessage())
        if not m:
            return True
        if record.exc_info and record.exc_info[0] is not None and issubclass(record.exc_info[0], KeyboardInterrupt):
            self.interrupted.add(m[1])
            return False
        record.exc_info, record.exc_text = None, None
        return m[1] not in self.interrupted  # its second line, "failed with value None"


OPTUNA_TRIAL_LOGGER = "optuna.study._optimize"


def ended(study: optuna.Study, trial: optuna.trial.FrozenTrial, s: TuneSettings) -> None:
    """After each trial: its line, and trials.csv, best.yml and the figures as they now stand (an interrupted
    study keeps them up to date)."""
    print(trial_line(study, trial, s.trials) + study_eta(study, s), flush=True)
    write_outputs(study, s)


def _quiet_worker() -> None:
    """A worker's logging and threads: one torch thread (the envs have their own processes), Optuna's warnings
    only, a Ctrl-C without its traceback."""
    torch.set_num_threads(1)
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    trial_log = logging.getLogger(OPTUNA_TRIAL_LOGGER)
    if not any(isinstance(f, QuietInterrupt) for f in trial_log.filters):
        trial_log.addFilter(QuietInterrupt())


CATCH = (RuntimeError, ValueError, FloatingPointError, ZeroDivisionError, OSError)  # a failed trial, not a stop


def _worker(s: TuneSettings, worker: int = 0) -> None:
    _quiet_worker()
    study = create_study(s)
    reference = scripted_reference(study, s.space)
    study.sampler = make_sampler(sampler_seed(s.seed, len(study.trials), worker))
    objective = objective_fn(s, reference, announce=worker == 0)
    in_a_row = 0
    while finished(study) < s.trials:
        recover_dead_trials(study)
        done: list[optuna.trial.FrozenTrial] = []
        try:  # one trial per call: the budget is checked before each (exact --trials with several workers)
            study.optimize(objective, n_trials=1, catch=CATCH,
                           callbacks=[lambda st, t: (done.append(t), ended(st, t, s))])
        except OverBudget:
            return
        for t in done:
            in_a_row = in_a_row + 1 if failed_for_real(t) else 0 if t.state in FINISHED else in_a_row
        if in_a_row >= MAX_FAILED_IN_A_ROW:
            raise TooManyFailures(failures_line(study, in_a_row))


def _worker_process(s: TuneSettings, worker: int) -> None:
    """A worker of ``--n-jobs`` > 1: a stop after failed trials is its exit code (:data:`FAILED_EXIT`), which
    :func:`run` turns into the study's one line."""
    try:
        _worker(s, worker)
    except TooManyFailures:
        raise SystemExit(FAILED_EXIT) from None


def run(s: TuneSettings) -> optuna.Study:
    """Run (or continue) the study until it holds ``s.trials`` finished trials; write the outputs."""
    optuna.logging.set_verbosity(optuna.logging.WARNING)  # the command line says what the study is and does
    study = create_study(s)  # fails early (one line) on an unreachable storage or other settings
    scripted_reference(study, s.space)
    try:
        if s.ray is not None:
            _run_on_ray(s)
        elif s.n_jobs <= 1:
            _worker(s)
        else:
            ctx = mp.get_context("spawn")
            procs = [ctx.Process(target=_worker_process, args=(s, i)) for i in range(s.n_jobs)]
            for p in procs:
                p.start()
            try:
                for p in procs:
                    p.join()
            except KeyboardInterrupt:
                for p in procs:
                    p.terminate()
                raise
            if any(p.exitcode == FAILED_EXIT for p in procs):
                raise TooManyFailures(failures_line(create_study(s), MAX_FAILED_IN_A_ROW))
    except KeyboardInterrupt:
        write_outputs(create_study(s), s)  # the interrupted trial is a FAIL now: trials.csv says so
        raise
    study = create_study(s)
    recover_dead_trials(study)
    if finished(study) >= s.trials:
        try:
            confirm(study, s)
        except KeyboardInterrupt:
            write_outputs(study, s)  # the seeds scored so far are in the study: a rerun goes on from them
            raise
    write_outputs(study, s)
    return study


# ---------------------------------------------------------------------------- on a Ray cluster
@dataclass
class RayTrial:
    """What one trial run as a Ray task sends back to the driver: its number (None: the study held its budget
    already, no trial ran), its exported policy (a complete trial) and the worker's sampler, whose stream the
    worker's next trial goes on with."""

    number: int | None
    policy: bytes | None
    sampler: optuna.samplers.BaseSampler


def _ray_trial(s: TuneSettings, sampler: optuna.samplers.BaseSampler, token: str) -> RayTrial:
    """One trial on a Ray worker, as :func:`_worker` runs one: on the study's storage, training in a temporary
    folder of the node (no shared disk), the policy sent back."""
    _quiet_worker()
    with tempfile.TemporaryDirectory(prefix="g1fall-trial-") as tmp:
        here = replace(s, folder=Path(tmp))  # s.storage is the shared URL (never this folder's SQLite file)
        study = create_study(here)
        study.sampler = sampler
        objective = objective_fn(here, study.user_attrs["scripted_reference"], token=token)
        done: list[optuna.trial.FrozenTrial] = []
        try:
            study.optimize(objective, n_trials=1, catch=CATCH, callbacks=[lambda st, t: done.append(t)])
        except OverBudget:
            return RayTrial(None, None, study.sampler)
        t = done[0]
        policy = Path(t.user_attrs.get("run_dir", tmp)) / "policy.onnx"
        complete = t.state == optuna.trial.TrialState.COMPLETE and policy.is_file()
        return RayTrial(t.number, policy.read_bytes() if complete else None, study.sampler)


def _run_on_ray(s: TuneSettings) -> None:
    """The study's ``n_jobs`` workers as Ray tasks, one trial per task, each worker's sampler handed from one of its
    tasks to the next (the streams of :func:`_worker`: ``--ray --n-jobs 1`` draws what a local ``--n-jobs 1``
    draws). The driver keeps what workers on this machine write: each complete trial's policy in <study>/policies/,
    a line per ended trial, trials.csv and best.yml. A task that dies (its node lost): its trial is failed and its
    parameters queued again, and the worker goes on in a new task."""
    study = create_study(s)
    shared = replace(s, storage=s.shared_url)
    samplers = {w: make_sampler(sampler_seed(s.seed, len(study.trials), w)) for w in range(s.n_jobs)}
    tokens: dict[int, str] = {}
    in_a_row = dict.fromkeys(samplers, 0)
    tasks = cluster.Tasks(_ray_trial, num_cpus=s.cpus_per_trial, retries=0)  # a lost trial is requeued here

    def submit(worker: int) -> None:
        if finished(study) + len(tasks) < s.trials:
            tokens[worker] = uuid.uuid4().hex
            tasks.submit(worker, shared, samplers[worker], tokens[worker])

    try:
        for w in samplers:
            submit(w)
        while len(tasks):
            try:
                w, got = tasks.next()
            except cluster.TaskLost as exc:
                w = exc.key
                lost = recover_task_trials(study, tokens.pop(w), reason=str(exc))
                print(f"worker {w}: {exc}; trial {', '.join(map(str, lost)) or '(none started)'} failed, its "
                      "parameters queued again", flush=True)
                samplers[w] = make_sampler(sampler_seed(s.seed, len(study.trials), w))
                submit(w)
                continue
            tokens.pop(w)
            samplers[w] = got.sampler
            if got.number is None:
                continue  # the study holds its trials: this worker stops, as a local one does
            if got.policy is not None:
                folder = s.study_dir / POLICIES
                folder.mkdir(parents=True, exist_ok=True)
                write_atomic(folder / f"trial_{got.number}.onnx", lambda tmp: tmp.write_bytes(got.policy))
            t = next(t for t in study.get_trials(deepcopy=False) if t.number == got.number)
            ended(study, t, s)
            in_a_row[w] = in_a_row[w] + 1 if failed_for_real(t) else 0 if t.state in FINISHED else in_a_row[w]
            if in_a_row[w] < MAX_FAILED_IN_A_ROW:
                submit(w)
    except KeyboardInterrupt:
        tasks.cancel()
        for token in tokens.values():
            recover_task_trials(study, token, requeue=False, reason="interrupted (Ctrl-C)")
        raise
    except cluster.RunStopped as exc:
        tasks.cancel()
        for token in tokens.values():
            recover_task_trials(study, token, reason=str(exc))
        raise TuneError(f"{exc}; finished trials are stored: rerun the same command to go on") from None
    finally:
        tasks.cancel()
    if any(n >= MAX_FAILED_IN_A_ROW for n in in_a_row.values()):
        raise TooManyFailures(failures_line(study, MAX_FAILED_IN_A_ROW))


# ---------------------------------------------------------------------------- the study's work and run time
# keys of the base hyperparams a trial does not read: the space file and the study set them
NOT_FROM_BASE = {"n_timesteps": "timesteps_per_trial of the space file (--timesteps-per-trial)",
                 "n_envs": "n_envs of the space file", "train.eval_every": "the study (no selection evaluation)",
                 "train.checkpoint_every": "the study (no checkpoints)"}
# the default study's measured trials, where this machine has no rate recorded yet: 4.4-6.8 min a trial on the
# project's 2-core machine with nothing else running (README, "Tuning")
REFERENCE_TRIAL_MINUTES = (4.4, 6.8)


def check_base_overrides(keys: list[str]) -> None:
    """TuneError for a ``-p`` key of the base hyperparams that trials do not use (it would be silently ignored)."""
    for key in keys:
        if key in NOT_FROM_BASE:
            raise TuneError(f"-p {key} does not apply to tune: trials take it from {NOT_FROM_BASE[key]}; accepted: "
                            "-p with other keys of the base hyperparams")


def check_folder(s: TuneSettings) -> None:
    """TuneError where --log-dir names the folder a study of the old layout lives under (LOG_DIR/tune/STUDY/):
    rerunning an old command would otherwise start a new, empty study beside it."""
    old = s.study_dir / "tune" / s.study_name
    if s.storage is None and (old / "study.db").is_file() and not (s.study_dir / "study.db").is_file():
        raise TuneError(f"study '{s.study_name}' is in {old}, and --log-dir names the study folder itself; "
                        f"accepted: --log-dir {old} to continue it")


@dataclass
class TunePlan:
    """The work left in a study: trials of whole rollouts, the evaluations of the tuning subset each takes, the
    scripted reference (once per study) and the confirmation; and how long they take."""

    trials_left: int
    finished: int
    steps_per_trial: int
    evals_per_trial: int  # intermediate scorings, then the final one
    reference_done: bool
    confirm_evals: int  # rescorings of the best trials, scripted references of the confirm seeds (2 algorithms)
    n_jobs: int
    train_setup: dict
    subset: dict
    durations: list[float]  # seconds of the study's finished trials, oldest first

    def trial_seconds(self, steps_per_s: float, eval_s: float) -> float:
        return self.steps_per_trial / steps_per_s + self.evals_per_trial * eval_s

    def rest_seconds(self, eval_s: float) -> float:
        """The reference (if still to do) and the confirmation."""
        return (0 if self.reference_done else 2 * eval_s) + self.confirm_evals * eval_s

    def study_seconds(self, trial_s: float, eval_s: float, trials_left: int | None = None) -> float:
        left = self.trials_left if trials_left is None else trials_left
        return math.ceil(left / self.n_jobs) * trial_s + self.rest_seconds(eval_s)

    def work(self, s: TuneSettings) -> str:
        done = f"{self.finished} finished, " if self.finished else ""
        return (f"{done}{self.trials_left} trials to run × {self.steps_per_trial:,} env steps "
                f"({self.steps_per_trial // s.rollout:,} rollouts of {s.space.n_envs} × {s.base_cfg.ppo.n_steps}) = "
                f"{self.trials_left * self.steps_per_trial:,} env steps, each trial scored {self.evals_per_trial} "
                f"times on the tuning subset ({self.subset['configs']} configs × {self.subset['eval_rollouts']} "
                f"rollouts)" + (f"; then {self.confirm_evals} scorings to confirm the best" if self.confirm_evals else ""))

    def estimate(self, s: TuneSettings) -> str:
        """The study's run time before it starts: from its own finished trials, else this machine's recorded
        rates, else the project's measured trials for the default study."""
        sub = recorded_rate("tune-subset", self.subset)
        eval_s = sub["seconds"] if sub else None
        if self.trials_left == 0:
            return f"no trial left to run; the confirmation: ~{duration(self.rest_seconds(eval_s or 0))}"
        if self.durations:
            mean = float(np.mean(self.durations[-10:]))
            return (f"estimated {duration(self.study_seconds(mean, eval_s or 0))} ({self.trials_left} trials at the "
                    f"{mean / 60:.1f} min of this study's last finished ones); refined after each trial")
        rate = recorded_rate("train", self.train_setup)
        if rate and rate.get("steps_per_s"):
            trial_s = self.trial_seconds(rate["steps_per_s"], eval_s or 0.0)
            scoring = f"{eval_s:.0f} s per scoring" if eval_s is not None else "the scorings not timed yet"
            return (f"estimated {duration(self.study_seconds(trial_s, eval_s or 0.0))}: {trial_s / 60:.1f} min a "
                    f"trial at {rate['steps_per_s']:,.0f} env steps/s and {scoring} (measured on this machine "
                    f"{rate['when']}); refined after each trial")
        if is_default(s):
            low, high = (self.study_seconds(m * 60, 0) for m in REFERENCE_TRIAL_MINUTES)
            return (f"estimated {duration(low)} – {duration(high)}: the default study's trials took "
                    f"{REFERENCE_TRIAL_MINUTES[0]}–{REFERENCE_TRIAL_MINUTES[1]} min on 2 cores (README, Tuning; this "
                    "machine has no rate recorded yet); refined after the first rollout and after each trial")
        return ("no rate recorded on this machine for this setup yet: the first estimate follows the first rollout "
                "of the first trial")


def is_default(s: TuneSettings) -> bool:
    """The study of the default files: what the project's measured trial times are for."""
    return (s.space == load_space() and s.base_cfg == config_mod.load() and s.timesteps_per_trial is None
            and s.objective == "scalar" and not s.tune_ppo and s.n_jobs == 1)


def trial_durations(study: optuna.Study) -> list[float]:
    """Seconds of the study's finished trials, in the order they finished."""
    done = [t for t in study.get_trials(deepcopy=False, states=FINISHED) if t.datetime_start and t.datetime_complete]
    return [(t.datetime_complete - t.datetime_start).total_seconds()
            for t in sorted(done, key=lambda t: t.datetime_complete)]


def plan(s: TuneSettings) -> TunePlan:
    """What :func:`run` has left to do in the study (it opens the storage: a bad one fails here, in one line)."""
    if s.storage is None and not (s.study_dir / "study.db").is_file():
        return plan_of(s)  # a new SQLite study: nothing to read, and creating it is run's first step
    optuna.logging.set_verbosity(optuna.logging.WARNING)  # its "A new study created" line is the plan's to say
    return plan_of(s, create_study(s))


def plan_of(s: TuneSettings, study: optuna.Study | None = None) -> TunePlan:
    """:func:`plan` of an open study; without one, of a study with no trial finished."""
    n_done = finished(study) if study is not None else 0
    steps = s.steps_per_trial
    # TrialCallback scores a scalar study's trials as they go, every report_every steps
    intermediate = steps // s.space.report_every if s.objective == "scalar" else 0
    return TunePlan(max(0, s.trials - n_done), n_done, steps, intermediate + 1,
                    study is not None and "scripted_reference" in study.user_attrs, confirm_scorings(s), s.n_jobs,
                    speed_setup(trial_config(s.base_cfg), s.space.n_envs), subset_setup(s.space),
                    trial_durations(study) if study is not None else [])


def trial_config(base: TrainConfig) -> TrainConfig:
    """A trial's training settings beside its weights: no selection evaluation, no checkpoints."""
    return replace(base, train=replace(base.train, eval_every=0, checkpoint_every=10**12))


def study_eta(study: optuna.Study, s: TuneSettings) -> str:
    """"; study ETA ~2 h 10 min (20 trials × 6.3 min)" after a trial, from the study's finished trials."""
    left = s.trials - finished(study)
    took = trial_durations(study)
    if left <= 0 or not took:
        return ""
    mean = float(np.mean(took[-10:]))
    sub = recorded_rate("tune-subset", subset_setup(s.space))
    eta = math.ceil(left / s.n_jobs) * mean + confirm_scorings(s) * (sub["seconds"] if sub else 0.0)
    confirm = ", then the confirmation" if confirm_scorings(s) else ""
    return f"; study ETA ~{duration(eta)} ({left} trial{'' if left == 1 else 's'} × {mean / 60:.1f} min{confirm})"


def first_estimate(number: int, steps_per_s: float, s: TuneSettings) -> str:
    """The first measured estimate, from a trial's first rollout and update."""
    sub = recorded_rate("tune-subset", subset_setup(s.space))
    eval_s = sub["seconds"] if sub else 0.0
    work = plan_of(s)
    trial_s = work.trial_seconds(steps_per_s, eval_s)
    return (f"trial {number}: {steps_per_s:,.0f} env steps/s over its first rollout, {eval_s:.0f} s per scoring: "
            f"~{trial_s / 60:.1f} min a trial, the study ~{duration(work.study_seconds(trial_s, eval_s))}")


def confirm_scorings(s: TuneSettings) -> int:
    """Scorings of the tuning subset a finished scalar study's confirmation runs: the best trials at each confirm
    seed, and the scripted reference there (two algorithms)."""
    if s.objective != "scalar" or not s.space.confirm_top:
        return 0
    return (s.space.confirm_top + 2) * len(s.space.confirm_seeds)


def best_trials(study: optuna.Study) -> list[optuna.trial.FrozenTrial]:
    try:
        return list(study.best_trials) if len(study.directions) > 1 else [study.best_trial]
    except ValueError:
        return []


def best_by_score(study: optuna.Study) -> optuna.trial.FrozenTrial | None:
    """The best trial by the scalar score (for a multi-objective study: of its Pareto front), None before any."""
    return min(best_trials(study), key=lambda t: t.user_attrs.get("score", math.inf), default=None)


# ---------------------------------------------------------------------------- confirmation
POLICIES = "policies"  # <study>/policies/trial_<N>.onnx: the candidates a confirmation rescores


def top_complete(trials: list[optuna.trial.FrozenTrial], k: int) -> list[optuna.trial.FrozenTrial]:
    """The ``k`` complete trials with the lowest score (a scalar study's), best first."""
    complete = [t for t in trials if t.state == optuna.trial.TrialState.COMPLETE]
    return sorted(complete, key=lambda t: t.value)[:k]


def read_study(sqlite_file: Path, study_name: str) -> tuple[list[optuna.trial.FrozenTrial], dict]:
    """A study's trials and user attributes from a copy of its SQLite file: the study may be running, and loading
    may write to the file it opens (the benchmarks' and the README generator's reader)."""
    with tempfile.TemporaryDirectory() as tmp:
        copy = Path(tmp) / "study.db"
        shutil.copyfile(sqlite_file, copy)
        optuna.logging.set_verbosity(optuna.logging.WARNING)
        study = optuna.load_study(study_name=study_name, storage=f"sqlite:///{copy}")
        return study.get_trials(deepcopy=False), study.user_attrs


def read_trials(sqlite_file: Path, study_name: str) -> list[optuna.trial.FrozenTrial]:
    """A study's trials, read as :func:`read_study` does."""
    return read_study(sqlite_file, study_name)[0]


def score_at(policy: str, space: Space, seed: int, references: dict[str, dict[str, float]]) -> tuple[dict, float]:
    """(metrics relative to the best scripted controller, scalar score) of ``policy`` on the tuning subset at
    subset seed ``seed``; the scripted reference of that seed is computed once into ``references``."""
    space = replace(space, seed=seed)
    if str(seed) not in references:
        references[str(seed)] = benchmark.scripted_reference(tune_subset(space), space.eval_rollouts, seed)
    n = normalise(subset_metrics(policy, "ours", space), references[str(seed)])
    return n, scalar_score(n)


def trial_policy(trial: optuna.trial.FrozenTrial, s: TuneSettings) -> Path:
    """A trial's exported policy: in its run folder as recorded, under this study's runs/ (a moved study), or
    the copy in <study>/policies/ (a study committed without its run folders, confirmed on another machine)."""
    run = Path(trial.user_attrs.get("run_dir", ""))
    places = (run / "policy.onnx", s.study_dir / "runs" / run.parent.name / run.name / "policy.onnx",
              s.study_dir / POLICIES / f"trial_{trial.number}.onnx")
    return next((p for p in places if p.is_file()), places[0])


def keep_top_policies(study: optuna.Study, s: TuneSettings) -> list[Path]:
    """Copy the policies of the ``confirm_top`` best complete trials into <study>/policies/ and remove the rest:
    the run folders are too large to keep (~3 MB a trial), these ~0.45 MB files are what a confirmation needs,
    so a study committed with them can be finished and confirmed on a fresh machine. Scalar studies only."""
    if len(study.directions) > 1 or not s.space.confirm_top:
        return []
    top = top_complete(study.get_trials(deepcopy=False), s.space.confirm_top)
    folder = s.study_dir / POLICIES
    folder.mkdir(parents=True, exist_ok=True)
    kept = []
    for t in top:
        dst, src = folder / f"trial_{t.number}.onnx", trial_policy(t, s)
        if not dst.is_file() and src.is_file():
            write_atomic(dst, lambda tmp, src=src: shutil.copyfile(src, tmp))  # workers share the folder
        if dst.is_file():
            kept.append(dst)
    for old in folder.glob("trial_*.onnx"):
        if old not in kept:
            old.unlink(missing_ok=True)
    return kept


def confirm(study: optuna.Study, s: TuneSettings) -> dict[str, dict[str, float]]:
    """Rescore the ``confirm_top`` best complete trials at the ``confirm_seeds`` subset seeds (other rollouts of
    the same configs, the scripted reference recomputed on them), each trial's exported policy as it is.

    Scores go into the study as they come (user attribute ``confirm``: {trial: {seed: score}}), so an
    interrupted or repeated confirmation reruns nothing. A trial whose run folder is not on this machine is
    skipped with a line. Scalar studies only. Returns the ``confirm`` attribute."""
    done: dict[str, dict[str, float]] = dict(study.user_attrs.get("confirm", {}))
    if len(study.directions) > 1 or not s.space.confirm_top or not s.space.confirm_seeds:
        return done
    refs: dict[str, dict[str, float]] = dict(study.user_attrs.get("confirm_reference", {}))
    for t in top_complete(study.get_trials(deepcopy=False), s.space.confirm_top):
        scores = dict(done.get(str(t.number), {}))
        todo = [seed for seed in s.space.confirm_seeds if str(seed) not in scores]
        if not todo:
            continue
        policy = trial_policy(t, s)
        if not policy.is_file():
            print(f"confirm: trial {t.number}'s policy {policy} is not on this machine; not rescored", flush=True)
            continue
        for seed in todo:
            known = len(refs)
            scores[str(seed)] = score_at(str(policy), s.space, seed, refs)[1]
            if len(refs) > known:
                study.set_user_attr("confirm_reference", refs)
            done[str(t.number)] = scores
            study.set_user_attr("confirm", done)
        mean = confirmed_mean(t, done, s.space)
        print(f"confirm: trial {t.number}: score {t.value:.4f} at seed {s.space.seed}, "
              + ", ".join(f"{scores[str(seed)]:.4f} at {seed}" for seed in s.space.confirm_seeds)
              + f"; mean {mean:.4f}", flush=True)
    return done


def confirmed_mean(trial: optuna.trial.FrozenTrial, done: dict, space: Space) -> float | None:
    """A trial's mean score over the subset's seed and every confirm seed; None until all are scored."""
    scores = done.get(str(trial.number))  # first: a multi-objective trial has no .value (it is never confirmed)
    if not scores or trial.value is None or any(str(seed) not in scores for seed in space.confirm_seeds):
        return None
    return float(np.mean([trial.value, *(scores[str(seed)] for seed in space.confirm_seeds)]))


def confirmed(study: optuna.Study, space: Space) -> list[tuple[optuna.trial.FrozenTrial, float]]:
    """(trial, mean) of every confirmed trial, the lowest confirmed mean score first; [] before any."""
    done = study.user_attrs.get("confirm", {})
    means = [(t, confirmed_mean(t, done, space)) for t in study.get_trials(
        deepcopy=False, states=(optuna.trial.TrialState.COMPLETE,)) if str(t.number) in done]
    return sorted(((t, m) for t, m in means if m is not None), key=lambda tm: tm[1])


def write_figures(study: optuna.Study, out: Path) -> list[Path]:
    """What a tuner looks at, beside best.yml: optimisation history, parameter importances (fANOVA) and,
    for a multi-objective study, the Pareto front; each needs enough finished trials and is skipped before."""
    # imported here, at the first figure: matplotlib would delay the study's first lines (its plan and estimate)
    import matplotlib

    matplotlib.use("Agg")  # figures are files; no display
    import matplotlib.pyplot as plt
    import optuna.visualization.matplotlib as vis

    done = study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.COMPLETE,))
    multi = len(study.directions) > 1
    # a multi-objective study is drawn by its trials' scalar score, the one best.yml is picked by
    score = {"target": lambda t: t.user_attrs.get("score", math.nan), "target_name": "score"} if multi else {}
    plots = []
    if len(done) >= 1:
        plots.append(("history", lambda: vis.plot_optimization_history(study, **score)))
    if len(done) >= 2 and len({tuple(sorted(t.params.items())) for t in done}) >= 2:
        plots.append(("importances", lambda: vis.plot_param_importances(study, **score)))
    if multi and done:
        plots.append(("pareto", lambda: vis.plot_pareto_front(study, target_names=["CF/ref", "E/ref", "AI/ref"])))
    written = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # Optuna marks its matplotlib backend experimental
        for name, draw in plots:
            try:
                ax = draw()
            except (ValueError, RuntimeError, ZeroDivisionError):  # e.g. importances of constant scores
                continue
            fig = (ax.flat[0] if hasattr(ax, "flat") else ax).figure
            fig.set_size_inches(9, 5)
            fig.tight_layout()
            path = out / f"{name}.png"
            write_atomic(path, lambda tmp: fig.savefig(tmp, dpi=100, format="png"))  # workers share the files
            plt.close(fig)
            written.append(path)
    return written


def write_outputs(study: optuna.Study, s: TuneSettings) -> None:
    """best.yml (a hyperparams file for g1fall train), trials.csv, the figures of :func:`write_figures` and the
    best trials' policies (:func:`keep_top_policies`)."""
    s.study_dir.mkdir(parents=True, exist_ok=True)
    write_figures(study, s.study_dir)
    keep_top_policies(study, s)
    pick = best_by_score(study)
    rescored = confirmed(study, s.space)
    if rescored:  # a finished study's pick: the best mean over the subset's seeds
        pick, mean = rescored[0]
        seeds = ", ".join(str(x) for x in (s.space.seed, *s.space.confirm_seeds))
        header = (f"# g1fall tune: study '{s.study_name}', trial {pick.number}, mean score {mean:.4f} over "
                  f"subset seeds {seeds} (the best of its {s.space.confirm_top} best trials rescored; "
                  f"{pick.value:.4f} at seed {s.space.seed}) ({SCORE})\n")
    elif pick is not None:
        header = (f"# g1fall tune: study '{s.study_name}', trial {pick.number}, score {pick.user_attrs.get('score'):.4f}"
                  f" ({SCORE})\n")
    if pick is not None:
        ppo = {k.removeprefix("ppo_"): v for k, v in pick.params.items() if k.startswith("ppo_")}
        cfg = with_trial(s.base_cfg, pick.user_attrs["reward_weights"], ppo)
        write_atomic(s.study_dir / "best.yml", lambda tmp: config_mod.dump(cfg, tmp, header=header))
    done = study.user_attrs.get("confirm", {})
    rows = []
    for t in study.get_trials(deepcopy=False):
        row = {"number": t.number, "state": t.state.name, "score": t.user_attrs.get("score"),
               "confirmed_score": confirmed_mean(t, done, s.space), "reason": t.user_attrs.get("reason", "")}
        for k in ("contact_force_vs_scripted", "motion_energy_vs_scripted", "actuation_impulse_vs_scripted"):
            row[k] = t.user_attrs.get(k)
        row.update(t.params)
        rows.append(row)
    if rows:
        keys = list(dict.fromkeys(k for r in rows for k in r))
        def write_csv(tmp: Path) -> None:
            with open(tmp, "w", newline="") as f:
                w = csv.DictWriter(f, fieldnames=keys)
                w.writeheader()
                w.writerows(rows)

        write_atomic(s.study_dir / "trials.csv", write_csv)
