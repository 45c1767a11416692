"""``g1fall train``: run folders, vec envs, callbacks, checkpoints and resume around :class:`FallPPO` (or, with
``algo: recurrent_ppo``, :class:`~g1fall.learn.recurrent.FallRecurrentPPO`: the same run folder and callbacks).

Run folder ``<log_dir>/ppo/G1Fall-v0_<n>/`` (rl-zoo3 layout)::

    config.yml, command.txt         the resolved hyperparameters and the command line
    run.json                        the run's seed (a resume goes on with it)
    events.out.tfevents.*, progress.csv   TensorBoard / CSV: PPO, rewards/<term>, curriculum/p, eval/*
                                    (a resumed run adds progress_<steps>.csv)
    checkpoints/model_<steps>_steps.zip + model_vecnormalize_<steps>_steps.npz   every checkpoint_every and at
                                    the last step (written atomically: a kill mid-write leaves the previous one
                                    newest)
    best_model.zip, best_vecnormalize.npz      best by the damage metrics on the evaluation subset
    final_model.zip, vecnormalize.npz          at the end (or on Ctrl-C)
    eval.csv                        the evaluation subset's metrics at every evaluation

The statistics are arrays (:class:`g1fall.learn.runs.Statistics`), not VecNormalize pickles, and a resume rebuilds
the model from config.yml before it reads the weights (:func:`g1fall.learn.runs.load_model`): a run folder from
someone else runs no code. The folder is locked while a process trains in it (:func:`g1fall.sim.files.lock_folder`).
"""

from __future__ import annotations

import csv
import dataclasses
import json
import re
import shlex
import shutil
import sys
import time
import warnings
import zipfile
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
import yaml
from stable_baselines3.common.callbacks import BaseCallback, CallbackList
from stable_baselines3.common.logger import CSVOutputFormat, Logger, TensorBoardOutputFormat, make_output_format
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.save_util import load_from_zip_file
from stable_baselines3.common.utils import FloatSchedule, set_random_seed
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecEnv, VecNormalize
from torch.utils.tensorboard import SummaryWriter

from g1fall.bench.benchmark import (
    TRAIN_SELECTION_SEED,
    AlgorithmSpec,
    duration,
    record_rate,
    recorded_rate,
    scripted_reference,
    selection_subset,
    subset_metrics,
)
from g1fall.bench.controllers import PolicyError
from g1fall.contract import Actuation
from g1fall.learn import ENV_ID
from g1fall.learn import config as config_mod
from g1fall.learn.algo import FallPPO, LinearDecay
from g1fall.learn.config import TrainConfig
from g1fall.learn.curriculum import CurriculumCallback
from g1fall.learn.env import EnvConfig, G1FallEnv
from g1fall.learn.export import policy_of_model
from g1fall.learn.recurrent import FallRecurrentPPO
from g1fall.learn.runs import (
    STATS_SUFFIX,
    checkpoint_stats,
    checkpoints,
    load_model,
    load_statistics,
    make_model,
    model_data,
    pickle_refused,
    save_statistics,
    start_command,
    typed_command,
    write_atomic,
)
from g1fall.learn.vec_env import SharedMemoryVecEnv, WorkerDied, close_promptly
from g1fall.sim.assets import parse_yaml
from g1fall.sim.files import LOCK_FILE, FolderInUse, lock_folder

NORM_KEYS = ["obs", "history", "privileged"]


# ---------------------------------------------------------------------------- building blocks
def _make_env(env_cfg: EnvConfig, seed: int) -> Callable[[], G1FallEnv]:
    def init():
        torch.set_num_threads(1)
        env = Monitor(G1FallEnv(env_cfg))
        env.reset(seed=seed)
        return env

    return init


def make_vec_env(cfg: TrainConfig, n_envs: int, seed: int) -> VecEnv:
    """``vec_env``: ``shared`` (default: shared-memory workers plus the main process, all cores),
    ``subproc`` (SB3's SubprocVecEnv, one env per process) or ``dummy`` (all envs in the main process)."""
    env_cfg = cfg.env_config()
    fns = [_make_env(env_cfg, seed + i) for i in range(n_envs)]
    if n_envs == 1 or cfg.vec_env == "dummy":
        return DummyVecEnv(fns)
    if cfg.vec_env == "subproc":
        return SubprocVecEnv(fns, start_method="forkserver")
    return SharedMemoryVecEnv(fns, n_workers=cfg.n_workers)


def next_run_dir(log_dir: Path) -> Path:
    """``log_dir/ppo/G1Fall-v0_<n>`` with the next free n (safe when several processes start at once)."""
    base = log_dir / "ppo"
    base.mkdir(parents=True, exist_ok=True)
    while True:
        ids = [int(m.group(1)) for p in base.iterdir() if (m := re.fullmatch(rf"{ENV_ID}_(\d+)", p.name))]
        run = base / f"{ENV_ID}_{max(ids, default=0) + 1}"
        try:
            run.mkdir()
            return run
        except FileExistsError:
            continue


class ResumedTensorBoard(TensorBoardOutputFormat):
    """SB3's TensorBoard writer for a run resumed at ``purge_step``: TensorBoard hides the earlier events at or
    after that step (logged after the checkpoint, before the stop), so that no step is shown twice."""

    def __init__(self, folder: str, purge_step: int):
        self.writer = SummaryWriter(log_dir=folder, purge_step=purge_step)
        self._is_closed = False


def _logger(run_dir: Path, start_steps: int) -> Logger:
    """TensorBoard events plus progress.csv; a resumed run writes progress_<steps>.csv beside it (SB3's CSV
    writer truncates its file) and purges the TensorBoard events from ``start_steps`` on."""
    name = "progress.csv" if start_steps == 0 else f"progress_{start_steps}.csv"
    tensorboard = (make_output_format("tensorboard", str(run_dir)) if start_steps == 0 else
                   ResumedTensorBoard(str(run_dir), start_steps))
    return Logger(str(run_dir), [tensorboard, CSVOutputFormat(str(run_dir / name))])


class TrainError(ValueError):
    """A run that cannot be trained or resumed as asked; one-line message."""


def save_model(model, venv: VecEnv | None, zip_path: Path, stats_path: Path | None) -> None:
    """The model (and its VecNormalize statistics, an .npz: :func:`~g1fall.learn.runs.save_statistics`), each
    written atomically; the statistics first, so that a model file, which :func:`checkpoints` keys on, always has
    its statistics beside it."""
    if stats_path is not None and isinstance(venv, VecNormalize):
        save_statistics(venv, stats_path)

    def write_zip(tmp: Path) -> None:
        with open(tmp, "wb") as f:
            model.save(f)

    write_atomic(zip_path, write_zip)


def save_checkpoint(model, venv: VecEnv | None, run_dir: Path, steps: int) -> None:
    folder = run_dir / "checkpoints"
    folder.mkdir(parents=True, exist_ok=True)
    save_model(model, venv, folder / f"model_{steps}_steps.zip", checkpoint_stats(run_dir, steps))


class StepSchedule:
    """Due at the first step at or past each multiple of ``every`` env steps since the run began, so that a resumed
    run checkpoints and evaluates at the steps an uninterrupted one would (SB3's CheckpointCallback counts calls
    since the start of ``learn``: a run resumed at 8,152,144 wrote 8,652,144, 9,152,144, …, and a selection rule's
    "12M" was no checkpoint of it)."""

    def __init__(self, every: int):
        self.every = every
        self._mark = 0

    def start(self, steps: int) -> None:
        self._mark = steps // self.every

    def due(self, steps: int) -> bool:
        mark = steps // self.every
        if mark <= self._mark:
            return False
        self._mark = mark
        return True


class AtomicCheckpointCallback(BaseCallback):
    """SB3's CheckpointCallback files, written atomically (:func:`save_checkpoint`), every ``every`` env steps of
    the run (:class:`StepSchedule`)."""

    def __init__(self, every: int, run_dir: Path):
        super().__init__()
        self.schedule, self.run_dir = StepSchedule(every), run_dir

    def _on_training_start(self) -> None:
        self.schedule.start(self.num_timesteps)

    def _on_step(self) -> bool:
        if self.schedule.due(self.num_timesteps):
            save_checkpoint(self.model, self.model.get_vec_normalize_env(), self.run_dir, self.num_timesteps)
        return True


def widen_checkpoint(model_zip: Path, stats_file: Path, cfg: TrainConfig, run_dir: Path, seed: int = 0,
                     new_log_std: float | None = None, new_mean: float = 0.0, trust_pickle: bool = False) -> int:
    """Write a checkpoint of ``cfg``'s policy into ``run_dir`` from a checkpoint whose action has fewer entries
    (a run of the 29-action mapping warm-starting one with the hold action): every weight is copied, the new
    action rows are zero, their biases ``new_mean`` and their log-std ``new_log_std`` (default the config's
    ``log_std_init``). With the default mean 0 the deterministic policy releases the hold at the first tick it may
    and is the old policy from there; 1 starts it as DPC's hold. The optimizer starts afresh (its moments do not fit
    the new shapes); the step count, the VecNormalize statistics (``stats_file``: an .npz, or an old pickle with
    ``trust_pickle``) and φ's optimizer carry over. Returns the checkpoint's step count. The run's config.yml is
    ``cfg`` (a resume compares against it). The old checkpoint's weights are read as tensors: nothing is unpickled."""
    if cfg.algo != "fall_ppo":
        raise TrainError(f"cannot widen to algo {cfg.algo}: the hold action is FallPPO's; accepted: algo fall_ppo")
    try:
        data = model_data(model_zip)
        _, params, _ = load_from_zip_file(model_zip, load_data=False, device="cpu")
        old_state, old_adaptation = params["policy"], params.get("adaptation_optimizer")
        stats = load_statistics(stats_file, trust_pickle)
    except PolicyError as exc:
        raise TrainError(str(exc)) from None
    except Exception as exc:  # a truncated zip, an .pth that is no state dict
        raise TrainError(f"cannot widen '{model_zip}': {type(exc).__name__}: {exc}") from None
    steps, updates = data.get("num_timesteps"), data.get("_n_updates", 0)
    if not isinstance(steps, int) or "action_net.weight" not in old_state:
        raise TrainError(f"cannot widen '{model_zip}': not a g1fall checkpoint (no step count or action network)")
    inner = DummyVecEnv([_make_env(cfg.env_config(), seed)])
    # the hold action adds an action and the observation hold_live, which is not normalised
    venv = stats.vecnormalize(inner)
    try:
        with warnings.catch_warnings():  # SB3 warns that one env's rollout is shorter than a minibatch: unused here
            warnings.simplefilter("ignore", UserWarning)
            model = make_model(cfg, venv, seed)
        n_old, n_new = old_state["action_net.weight"].shape[0], model.action_space.shape[0]
        if n_new <= n_old:
            raise TrainError(f"cannot widen '{model_zip}': its action has {n_old} entries, the config's {n_new}; "
                             "accepted: a config with more actions (env.leg_gain_max > 0 for a 29-action run)")
        log_std = cfg.policy_kwargs.log_std_init if new_log_std is None else new_log_std
        new_state, widened = model.policy.state_dict(), {"action_net.weight", "action_net.bias", "log_std"}
        for key, value in old_state.items():
            target = new_state.get(key)
            if target is None:
                raise TrainError(f"cannot widen '{model_zip}': its {key} is not in the config's policy")
            if key in widened:
                target.fill_({"log_std": log_std, "action_net.bias": new_mean}.get(key, 0.0))
                target[:n_old] = value
            elif target.shape == value.shape:
                target.copy_(value)
            else:
                raise TrainError(f"cannot widen '{model_zip}': its {key} has shape {tuple(value.shape)}, the "
                                 f"config's {tuple(target.shape)}; only the action may differ")
        model.policy.load_state_dict(new_state)
        if old_adaptation is not None and model.adaptation_optimizer is not None:
            model.adaptation_optimizer.load_state_dict(old_adaptation)
        model.num_timesteps, model._n_updates = steps, int(updates) if isinstance(updates, int) else 0
        with _lock(run_dir):
            save_checkpoint(model, venv, run_dir, steps)
            config_mod.dump(cfg, run_dir / "config.yml")  # what the new checkpoint keeps (its ppo block is cfg's)
    finally:
        venv.close()
    return steps


RUN_FILE = "run.json"


def recorded_seed(run_dir: Path) -> int:
    """The seed a run was started with: run.json, else the first command line of command.txt (``--seed N``,
    runs from before run.json), else 0 (the default)."""
    try:
        return int(json.loads((run_dir / RUN_FILE).read_text())["seed"])
    except (OSError, ValueError, KeyError, TypeError):
        pass
    try:
        words = shlex.split(start_command(run_dir) or "")
    except ValueError:
        return 0
    for i, word in enumerate(words):
        if word == "--seed" and i + 1 < len(words) and words[i + 1].lstrip("-").isdigit():
            return int(words[i + 1])
        if word.startswith("--seed="):
            try:
                return int(word.split("=", 1)[1])
            except ValueError:
                return 0
    return 0


def run_seed(resume: Path | None, seed: int | None) -> int:
    """The seed to train with: ``seed`` (default 0) for a new run; a resume goes on with the run's own seed, and
    a different ``seed`` is refused (it would mix two seeds in one run)."""
    if resume is None:
        return 0 if seed is None else seed
    own = recorded_seed(resume)
    if seed is not None and seed != own:
        raise TrainError(f"bad --seed {seed} for --resume {resume}: the run was started with seed {own}; "
                         f"accepted: --seed {own} or no --seed")
    return own


def _load_checkpoint(run_dir: Path, venv: VecEnv, cfg: TrainConfig, seed: int, warn: Callable[[str], None],
                     device: str = "cpu", trust_pickle: bool = False
                     ) -> tuple[VecNormalize, FallPPO | FallRecurrentPPO]:
    """(VecNormalize, model) from the newest checkpoint that loads, the model rebuilt from ``cfg`` with the
    checkpoint's weights (:func:`~g1fall.learn.runs.load_model`); a truncated or unreadable newer one is skipped
    with a one-line warning, and so is one with pickled statistics without ``trust_pickle``. :class:`TrainError`
    when none loads."""
    found = checkpoints(run_dir)
    if not found:
        raise TrainError(f"cannot resume '{run_dir}': no checkpoint with VecNormalize statistics in "
                         f"{run_dir / 'checkpoints'}")
    skipped_pickles = False
    for zip_path, stats_path, steps in reversed(found):
        if stats_path.suffix != STATS_SUFFIX and not trust_pickle:
            skipped_pickles = True
            warn(f"checkpoint at {steps} steps in {run_dir / 'checkpoints'} has pickled statistics "
                 "(--trust-pickle reads them); trying the one before")
            continue
        try:
            norm = load_statistics(stats_path, trust_pickle, warn).vecnormalize(venv)
            return norm, load_model(zip_path, cfg, norm, seed, device)
        except PolicyError as exc:  # truncated zip or statistics, weights of another network
            warn(f"checkpoint at {steps} steps in {run_dir / 'checkpoints'} is unreadable ({exc}); trying the "
                 "one before")
    hint = "; --trust-pickle reads pickled statistics of a run you made yourself" if skipped_pickles else ""
    raise TrainError(f"cannot resume '{run_dir}': no checkpoint in {run_dir / 'checkpoints'} could be read{hint}")


# what a checkpoint keeps: another hyperparams file on --resume may change everything else (the env, reward
# weights, curriculum, train settings: a fine-tune), but these would be silently ignored or mixed
CHECKPOINT_SECTIONS = ("policy_kwargs", "ppo", "roa", "lcp", "recurrent", "normalize")


def _check_fine_tune(run_dir: Path, cfg: TrainConfig) -> None:
    """Refuse a resume whose hyperparams differ from the run's own in what the checkpoint keeps."""
    try:
        own = config_mod.load(run_dir / "config.yml")
    except config_mod.ConfigError as exc:
        raise TrainError(f"cannot resume '{run_dir}': its config.yml is unreadable ({exc})") from None
    changed = ["algo"] if cfg.algo != own.algo else []
    changed += [f"{section}.{key}" for section in CHECKPOINT_SECTIONS
                for key, value in dataclasses.asdict(getattr(cfg, section)).items()
                if dataclasses.asdict(getattr(own, section))[key] != value]
    if changed:
        raise TrainError(f"cannot resume '{run_dir}' with other {', '.join(changed)}: its checkpoint keeps "
                         f"algo, {', '.join(CHECKPOINT_SECTIONS)}; a hyperparams file on --resume may change the env, "
                         "reward_weights, curriculum and train settings")


def _remove_if_unstarted(run_dir: Path) -> None:
    """Remove a new run folder that holds nothing but what :func:`train` wrote before training started."""
    try:
        if {p.name for p in run_dir.iterdir()} <= {"config.yml", "command.txt", RUN_FILE, LOCK_FILE}:
            shutil.rmtree(run_dir)
    except OSError:
        pass


# ---------------------------------------------------------------------------- command-line settings
def parse_value(text: str):
    """A ``-p`` value, typed as YAML types it (numbers, true/false, [lists], {mappings}, names), with numbers in
    any notation Python reads: YAML 1.1 leaves ``3e-4`` a string."""
    try:
        value = parse_yaml(text) if text.strip() else ""  # the strict reader of the YAML files: no aliases
    except yaml.YAMLError as exc:
        raise config_mod.ConfigError(f"bad value '{text}': not YAML ({str(exc).splitlines()[0]})") from None
    if isinstance(value, str):
        try:
            return float(value)
        except ValueError:
            return value
    return value


def parse_override(text: str) -> tuple[str, object]:
    """``KEY=VALUE`` (or rl-zoo3's ``KEY:VALUE``), KEY a dotted path into the hyperparams block."""
    key, sep, value = text.partition("=")
    if not sep:
        key, sep, value = text.partition(":")
    key = key.strip()
    if not sep or not key or not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z0-9_]+)*", key):
        raise config_mod.ConfigError(f"bad -p '{text}'; accepted: KEY=VALUE with KEY a dotted path into the "
                                     "hyperparams, e.g. -p ppo.learning_rate=3e-4 -p n_envs=8")
    return key, parse_value(value)


def _suggest(key: str) -> str:
    """"; did you mean ppo.learning_rate" for a bare key that lives in one or more sections."""
    homes = [f"{section}.{key}" for section, sub in config_mod.SCHEMA.items() if isinstance(sub, dict) and key in sub]
    return f"; did you mean {' or '.join(homes)}" if homes else ""


def apply_overrides(cfg: TrainConfig, overrides: Sequence[str], label: str | None = None) -> TrainConfig:
    """``cfg`` with each ``-p KEY=VALUE`` set, typed and checked by the hyperparams schema
    (:func:`g1fall.learn.config.parse`); :class:`~g1fall.learn.config.ConfigError` (one line naming the
    override, or ``label``: the option that set it) for a bad key or value."""
    for text in overrides:
        key, value = parse_override(text)
        block = cfg.to_dict()
        node, parts = block, key.split(".")
        for depth, part in enumerate(parts[:-1]):
            child = node.setdefault(part, {})
            if not isinstance(child, dict):
                raise config_mod.ConfigError(f"bad -p {text}: {'.'.join(parts[:depth + 1])} is a value, not a "
                                             f"section; accepted: -p {'.'.join(parts[:depth + 1])}=VALUE")
            node = child
        node[parts[-1]] = value
        try:
            cfg = config_mod.parse(block)
        except config_mod.ConfigError as exc:
            hint = _suggest(key) if len(parts) == 1 and key not in config_mod.SCHEMA else ""
            raise config_mod.ConfigError(f"bad {label or '-p ' + text}: {exc}{hint}") from None
    return cfg


def check_schedule(cfg: TrainConfig, total: int) -> None:
    """:class:`TrainError` for a learning-rate schedule that cannot run within ``total`` env steps."""
    lr_final, lr_start = cfg.train.lr_final, cfg.train.lr_anneal_start
    if lr_final is not None and lr_start >= total:
        raise TrainError(f"bad train.lr_anneal_start {lr_start}: the learning rate cannot anneal "
                         f"after the run's last step ({total}); accepted: a step below it")


def check_device(device: str) -> str:
    """``cpu``, or ``cuda`` / ``cuda:N`` where torch sees that GPU (the policy and its update there, the envs on the
    CPU); :class:`TrainError` otherwise."""
    if device == "cpu":
        return device
    if re.fullmatch(r"cuda(:\d+)?", device):
        index = int(device.partition(":")[2] or 0)
        if torch.cuda.is_available() and index < torch.cuda.device_count():
            return device
        seen = f"{torch.cuda.device_count()} CUDA device(s)" if torch.cuda.is_available() else "no CUDA device"
        raise TrainError(f"bad --device {device}: torch {torch.__version__} sees {seen} here; accepted: cpu"
                         + (f" or cuda:0..{torch.cuda.device_count() - 1}" if torch.cuda.is_available() else ""))
    raise TrainError(f"bad --device '{device}'; accepted: cpu, cuda or cuda:N")


def trained_steps(total: int, rollout: int, start: int = 0) -> int:
    """The env steps PPO stops at when asked for ``total``: it collects whole rollouts (``n_envs × n_steps``) from
    ``start`` until it reaches ``total``."""
    return start if total <= start else start + -(-(total - start) // rollout) * rollout


def rounding_note(option: str, asked: int, n_envs: int, n_steps: int, start: int = 0) -> str | None:
    """One line where ``asked`` env steps are not a whole number of rollouts: what will be trained instead."""
    steps = trained_steps(asked, n_envs * n_steps, start)
    if steps == asked:
        return None
    n = (steps - start) // (n_envs * n_steps)
    count = "one rollout" if n == 1 else f"{n:,} rollouts"
    return f"{option} {asked:,} rounded up to {steps:,}: {count} of {n_envs} × {n_steps}"


def speed_setup(cfg: TrainConfig, n_envs: int, device: str = "cpu") -> dict:
    """What a run's speed depends on: the key its measured rate is kept under (:func:`record_rate`)."""
    return {**({"algo": cfg.algo, "recurrent": dataclasses.asdict(cfg.recurrent)} if cfg.algo != "fall_ppo" else {}),
            "n_envs": n_envs, "vec_env": cfg.vec_env, "n_workers": cfg.n_workers, "device": device,
            "ppo": {k: getattr(cfg.ppo, k) for k in ("n_steps", "batch_size", "n_epochs")},
            "policy": dataclasses.asdict(cfg.policy_kwargs), "roa": [cfg.roa.enabled, cfg.roa.estimate_every],
            "lcp": [cfg.lcp.enabled, cfg.lcp.subsample, cfg.lcp.path], "episode_seconds": cfg.env.episode_seconds,
            "hold": cfg.env.leg_gain_max > 0, "threads": [cfg.train.torch_threads, cfg.train.learner_threads],
            "eval_rollouts": cfg.train.eval_rollouts}


# The shipped recipe's measured speed where this machine has none recorded yet: 1,331-2,021 env steps/s on the
# project's 2-core machine (README, "Speed"; benchmarks/train_speed.py)
REFERENCE_RATE = (1_331.0, 2_021.0)


def _count(n: int, what: str) -> str:
    return f"{n:,} {what}{'' if n == 1 else 's'}"


@dataclass
class TrainPlan:
    """The work of one ``g1fall train``: env steps, rollouts, evaluations and checkpoints, and how long it takes."""

    start: int
    steps: int  # where PPO stops: whole rollouts
    n_envs: int
    n_steps: int
    eval_every: int
    evaluations: int
    eval_configs: int
    eval_rollouts: int
    checkpoint_every: int
    checkpoints: int
    setup: dict

    @property
    def rollouts(self) -> int:
        return (self.steps - self.start) // (self.n_envs * self.n_steps)

    def seconds(self, steps_per_s: float, eval_s: float | None, done: int | None = None,
                evaluations_done: int = 0) -> float:
        """Time left from env step ``done`` (default: the start) at these rates."""
        done = self.start if done is None else done
        return max(0, self.steps - done) / steps_per_s + max(0, self.evaluations - evaluations_done) * (eval_s or 0.0)

    def work(self) -> str:
        resumed = f" from {self.start:,} to {self.steps:,}" if self.start else ""
        evals = (f"{_count(self.evaluations, 'selection evaluation')} ({self.eval_configs} configs × "
                 f"{self.eval_rollouts} rollouts, every {self.eval_every:,} steps)" if self.eval_every
                 else "no selection evaluation")
        return (f"{self.steps - self.start:,} env steps{resumed} ({_count(self.rollouts, 'rollout')} of {self.n_envs} × "
                f"{self.n_steps}), {evals}, {_count(self.checkpoints, 'checkpoint')} (every "
                f"{self.checkpoint_every:,} steps)")

    def estimate(self) -> str:
        """The run time before it starts: at this machine's recorded rate for the same setup, else the shipped
        recipe's measured range, else when the first estimate will come."""
        untimed = f" + {self.evaluations} selection evaluations (timed at the first)" if self.evaluations else ""
        rec = recorded_rate("train", self.setup)
        if rec and rec.get("steps_per_s"):
            eval_s = rec.get("eval_s") if self.evaluations else None
            rate = f"{rec['steps_per_s']:,.0f} env steps/s" + (f" and {eval_s:.0f} s per evaluation" if eval_s else "")
            return (f"estimated {duration(self.seconds(rec['steps_per_s'], eval_s))}{'' if eval_s else untimed} at "
                    f"{rate} (measured on this machine {rec['when']}); refined once this run's rate is measured")
        shipped = config_mod.load()
        if speed_setup(shipped, shipped.n_envs) == self.setup:
            low, high = (self.seconds(r, None) for r in reversed(REFERENCE_RATE))
            return (f"estimated {duration(low)} – {duration(high)}{untimed}: the shipped recipe ran at "
                    f"{REFERENCE_RATE[0]:,.0f}–{REFERENCE_RATE[1]:,.0f} env steps/s on 2 cores (README, Speed; this "
                    "machine has no rate recorded yet); refined once this run's rate is measured")
        return "no rate recorded on this machine for this setup yet: the first estimate follows the first rollout"


def _whole(model_zip: Path, stats: Path | None) -> bool:
    """A checkpoint's zip and statistics are not cut short (an .npz is a zip too; a .pkl is judged when loaded)."""
    return zipfile.is_zipfile(model_zip) and stats is not None and (stats.suffix != ".npz" or zipfile.is_zipfile(stats))


def plan(cfg: TrainConfig, timesteps: int | None = None, n_envs: int | None = None, resume: Path | None = None,
         device: str = "cpu") -> TrainPlan:
    """What :func:`train` will do with these arguments (a resume: from its newest checkpoint)."""
    n_envs = n_envs or cfg.n_envs
    total = timesteps or cfg.n_timesteps
    # the newest checkpoint whose files are whole: the resume (_load_checkpoint) skips a newer truncated one
    found = [c for c in checkpoints(resume) if _whole(*c[:2])] if resume else []
    start = found[-1][2] if found else 0
    steps = trained_steps(total, n_envs * cfg.ppo.n_steps, start)
    every, ckpt = cfg.train.eval_every, cfg.train.checkpoint_every
    evaluations = ((start == 0) + steps // every - start // every) if every > 0 else 0
    checkpoints_ = steps // ckpt - start // ckpt + (steps % ckpt != 0)
    return TrainPlan(start, steps, n_envs, cfg.ppo.n_steps, every, evaluations, len(selection_subset("train")),
                     cfg.train.eval_rollouts, ckpt, checkpoints_, speed_setup(cfg, n_envs, device))


# ---------------------------------------------------------------------------- callbacks
class RewardTermsCallback(BaseCallback):
    """Logs the per-episode sum of every reward term and the count of unstable episodes.

    Reads only the infos of finished episodes (``episode_reward_terms``, summed by the env), which is all
    that the shared-memory vec env passes on.
    """

    def __init__(self):
        super().__init__()
        self._episodes: list[dict[str, float]] = []
        self.unstable = 0
        self._t0 = time.time()
        self._steps0 = 0

    def _on_training_start(self) -> None:
        self._steps0 = self.num_timesteps

    def _on_step(self) -> bool:
        for info, done in zip(self.locals["infos"], self.locals["dones"]):
            if done:
                self._episodes.append(info.get("episode_reward_terms", {}))
                self.unstable += bool(info.get("unstable"))
        return True

    def _on_rollout_end(self) -> None:
        if self._episodes:
            for k in self._episodes[0]:
                self.logger.record(f"rewards/{k}", float(np.mean([e.get(k, 0.0) for e in self._episodes])))
            self._episodes = []
        self.logger.record("env/unstable_episodes", self.unstable)
        elapsed = time.time() - self._t0
        self.logger.record("time/env_steps_per_s", (self.num_timesteps - self._steps0) / max(elapsed, 1e-9))


class ProgressLines(BaseCallback):
    """How long the run takes, as it goes: the first estimate once a rollout and its update are done (the rate
    over the time not spent in selection evaluations, and the evaluations at their measured time), then, where
    ``lines`` (logs: ``nohup``, CI, where a progress bar shows nothing), one line every ``every`` seconds: steps
    done of the total, steps/s since the start, the curriculum's p, the best selection score, time left. The rate
    is kept for the next run's first estimate (:func:`record_rate`, under ``setup``)."""

    def __init__(self, total: int, curriculum: CurriculumCallback, run_dir: Path, every: float = 60.0,
                 evals: BenchmarkEvalCallback | None = None, plan: TrainPlan | None = None, lines: bool = True,
                 announce: bool = False, setup: dict | None = None):
        super().__init__()
        self.total, self.curriculum, self.run_dir, self.every = total, curriculum, run_dir, every
        self.evals, self.plan, self.lines, self.announce, self.setup = evals, plan, lines, announce, setup
        self._t0 = self._last = time.monotonic()
        self._steps0 = 0
        self._announced = False

    def _on_training_start(self) -> None:
        self._t0 = self._last = time.monotonic()
        self._steps0 = self.num_timesteps

    def _on_step(self) -> bool:
        now = time.monotonic()
        if self.lines and now - self._last >= self.every:
            self._last = now
            print(self.line(now), flush=True)
            self.keep_rate(now)
        return True

    def _on_rollout_start(self) -> None:
        # a rollout starts after the previous one's update: the first full cycle is timed here
        if self.num_timesteps > self._steps0 and not self._announced:
            self._announced = True
            now = time.monotonic()
            self.keep_rate(now)  # before the line: a Ctrl-C that follows the line must not lose the rate
            if self.announce:
                print(self.first_estimate(now), flush=True)

    def _on_training_end(self) -> None:
        self.keep_rate(time.monotonic())

    def _eval_seconds(self) -> list[float]:
        return list(self.evals.seconds) if self.evals is not None else []

    def rate(self, now: float) -> float:
        """Env steps per second since the start, selection evaluations left out."""
        working = now - self._t0 - sum(self._eval_seconds())
        return (self.num_timesteps - self._steps0) / max(working, 1e-9)

    def left(self, now: float) -> float:
        """Seconds to the end: the steps left at :meth:`rate`, and the evaluations left at their mean time."""
        rate = self.rate(now)
        if rate <= 0:
            return float("inf")
        took = self._eval_seconds()
        evals_left = 0
        if self.plan is not None and self.plan.eval_every and took:
            evals_left = max(0, self.plan.steps // self.plan.eval_every - self.num_timesteps // self.plan.eval_every)
        end = self.plan.steps if self.plan is not None else self.total  # PPO stops at a whole rollout
        return max(0, end - self.num_timesteps) / rate + evals_left * (float(np.mean(took)) if took else 0.0)

    def first_estimate(self, now: float) -> str:
        took = self._eval_seconds()
        evals = f" and {np.mean(took):.0f} s per selection evaluation" if took else ""
        return (f"measured over the first {duration(now - self._t0)}: {self.rate(now):,.0f} env steps/s{evals}; "
                f"estimated {duration(self.left(now))} left")

    def keep_rate(self, now: float) -> None:
        if self.setup is None or self.num_timesteps <= self._steps0:
            return
        took = self._eval_seconds()
        record_rate("train", self.setup, steps_per_s=round(self.rate(now), 1),
                    **({"eval_s": round(float(np.mean(took)), 1)} if took else {}))

    def line(self, now: float) -> str:
        rate = self.rate(now)
        left = self.left(now)
        best = self.run_dir / "best_score.txt"
        score = f", best selection score {best.read_text().strip()}" if best.is_file() else ""
        eta = f"{int(left // 3600)} h {int(left % 3600 // 60):02d} min" if left != float("inf") else "?"
        return (f"{self.num_timesteps:,} / {self.total:,} steps ({self.num_timesteps / self.total:.1%}), "
                f"{rate:,.0f} steps/s, p {self.curriculum.p:.2f}{score}, {eta} left")


class BenchmarkEvalCallback(BaseCallback):
    """Every ``every`` env steps of the run (:class:`StepSchedule`): the deployment policy (adaptation module only)
    on the training selection subset (off the README's grids and seeds); logs eval/* and keeps the best model by
    contact force + motion energy relative to the best scripted controller (the lower of DPC and the crouch, per
    metric)."""

    def __init__(self, run_dir: Path, every: int, n_rollouts: int, actuation: Actuation, seed: int | None = None):
        super().__init__()
        self.run_dir, self.n_rollouts, self.actuation = run_dir, n_rollouts, actuation
        self.schedule = StepSchedule(every)
        self.seed = TRAIN_SELECTION_SEED if seed is None else seed
        self.best = np.inf
        self.reference: dict[str, float] | None = None
        self.seconds: list[float] = []  # wall time of each evaluation this process ran (run time estimates)

    def _on_training_start(self) -> None:
        best_file = self.run_dir / "best_score.txt"
        if best_file.is_file():
            self.best = float(best_file.read_text())
        self.schedule.start(self.num_timesteps)
        if self.num_timesteps == 0:
            self.evaluate()

    def _on_step(self) -> bool:
        if self.schedule.due(self.num_timesteps):
            self.evaluate()
        return True

    def evaluate(self) -> dict[str, float]:
        t0 = time.monotonic()
        try:
            return self._evaluate()
        finally:
            self.seconds.append(time.monotonic() - t0)

    def _evaluate(self) -> dict[str, float]:
        venv = self.model.get_env()
        ctrl = policy_of_model(self.model, self.actuation)
        configs = selection_subset("train")
        if self.reference is None:
            self.reference = scripted_reference(configs, self.n_rollouts, self.seed)
        metrics = subset_metrics(configs, [AlgorithmSpec("ours", ctrl)], self.n_rollouts, self.seed)["ours"]
        score = sum(metrics[m] / self.reference[m] for m in ("contact_force", "motion_energy")) / 2
        for k, v in metrics.items():
            self.logger.record(f"eval/{k}", v)
        self.logger.record("eval/score_vs_scripted", score)
        row = {"timesteps": self.num_timesteps, **metrics, "score_vs_scripted": score,
               **{f"scripted_{k}": v for k, v in self.reference.items()}}
        path = self.run_dir / "eval.csv"
        new = not path.is_file()
        with open(path, "a", newline="") as f:
            w = csv.DictWriter(f, fieldnames=list(row))
            if new:
                w.writeheader()
            w.writerow(row)
        if score < self.best:
            self.best = score
            save_model(self.model, venv, self.run_dir / "best_model.zip",
                       self.run_dir / f"best_vecnormalize{STATS_SUFFIX}")
            write_atomic(self.run_dir / "best_score.txt", lambda tmp: tmp.write_text(f"{score:.6f}"))
        return metrics


# ---------------------------------------------------------------------------- train
def train(
    cfg: TrainConfig,
    log_dir: Path,
    seed: int | None = None,
    timesteps: int | None = None,
    n_envs: int | None = None,
    resume: Path | None = None,
    progress_bar: bool = True,
    command: str | None = None,
    extra_callbacks: list[BaseCallback] | None = None,
    warn: Callable[[str], None] | None = None,
    device: str = "cpu",
    started: Callable[[Path], None] | None = None,
    trust_pickle: bool = False,
) -> Path:
    """Train (or resume) and return the run folder.

    ``seed`` defaults to 0 for a new run and to the run's own seed on resume (:func:`run_seed`). A resume starts
    from the newest readable checkpoint; ``warn`` (default: stderr) gets one line per skipped one. ``device``:
    where the policy and its update run (:func:`check_device`; the envs step on the CPU). ``started`` gets the run
    folder once it exists. With ``progress_bar``, the first run time estimate is printed once a rollout and its
    update are done, and (without a terminal) a progress line every minute. Exceptions carry ``run_dir`` (None
    when a new run stopped before training started: its folder is removed). The run folder is locked while this
    runs (:class:`TrainError` when another process holds it), and a resume is checked (:func:`check_resume`;
    ``trust_pickle`` lets it read the pickled statistics of a run written before the .npz) before anything is
    written.
    """
    warn = warn or (lambda line: print(f"warning: {line}", file=sys.stderr))
    device = check_device(device)
    seed = run_seed(resume, seed)
    torch.set_num_threads(cfg.train.torch_threads)
    set_random_seed(seed)
    n_envs = n_envs or cfg.n_envs
    total = timesteps or cfg.n_timesteps
    check_schedule(cfg, total)
    if resume:
        run_dir = resume
        lock = _lock(run_dir)
        try:
            check_resume(run_dir, cfg, trust_pickle)
        except TrainError:
            lock.release()
            raise
    else:
        run_dir = next_run_dir(log_dir)
        lock = _lock(run_dir)
    try:
        return _train(cfg, run_dir, seed, total, n_envs, resume, progress_bar, command, extra_callbacks,
                      warn, device, started, trust_pickle)
    finally:
        lock.release()


def _lock(run_dir: Path):
    try:
        return lock_folder(run_dir)
    except FolderInUse as exc:
        raise TrainError(str(exc)) from None
    except OSError as exc:
        raise TrainError(f"cannot write to the run folder '{run_dir}': {exc.strerror or exc}") from None


def check_resume(run_dir: Path, cfg: TrainConfig, trust_pickle: bool = False) -> None:
    """Refuse (:class:`TrainError`, one line) a resume of ``run_dir`` with ``cfg`` that cannot go on: no
    checkpoint, other settings in what the checkpoint keeps (:func:`_check_fine_tune`), or pickled statistics at
    its newest checkpoint without ``trust_pickle``. Reads only: a refused resume has written nothing."""
    found = checkpoints(run_dir)
    if not found:
        raise TrainError(f"cannot resume '{run_dir}': no checkpoint with VecNormalize statistics in "
                         f"{run_dir / 'checkpoints'}")
    _check_fine_tune(run_dir, cfg)
    stats = found[-1][1]
    if stats.suffix != STATS_SUFFIX and not trust_pickle:
        raise TrainError(f"cannot resume '{run_dir}': {pickle_refused(stats)}")


def _train(cfg: TrainConfig, run_dir: Path, seed: int, total: int, n_envs: int,
           resume: Path | None, progress_bar: bool, command: str | None, extra_callbacks: list[BaseCallback] | None,
           warn: Callable[[str], None], device: str, started: Callable[[Path], None] | None,
           trust_pickle: bool) -> Path:
    """:func:`train` in its locked run folder."""
    lr_final, lr_start = cfg.train.lr_final, cfg.train.lr_anneal_start
    if started is not None:
        started(run_dir)
    work = plan(cfg, total, n_envs, resume, device)
    cfg = dataclasses.replace(cfg, n_envs=n_envs, n_timesteps=total)
    venv = None
    try:
        venv = make_vec_env(cfg, n_envs, seed)
        norm = cfg.normalize
        if resume:
            # seeded with the folder's seed, not the one the checkpoint recorded: a checkpoint copied into a run
            # folder of another seed (a fine-tune replicate, run.json) trains with the folder's seed
            venv, model = _load_checkpoint(run_dir, venv, cfg, seed, warn, device, trust_pickle)
        else:
            venv = VecNormalize(venv, norm_obs=norm.norm_obs, norm_reward=norm.norm_reward, clip_obs=norm.clip_obs,
                                clip_reward=norm.clip_reward, gamma=cfg.ppo.gamma, norm_obs_keys=NORM_KEYS)
            model = make_model(cfg, venv, seed, device)
        # once the checkpoint has loaded: a resume refused for want of a readable one has written nothing
        config_mod.dump(cfg, run_dir / "config.yml")
        with open(run_dir / "command.txt", "a") as f:
            f.write((command or typed_command(sys.argv)) + "\n")
        if not (run_dir / RUN_FILE).is_file():
            (run_dir / RUN_FILE).write_text(json.dumps({"seed": seed}))
    except BaseException as exc:  # nothing trained yet: a new run leaves no folder behind
        if venv is not None:
            close_promptly(venv)
        if not resume:
            _remove_if_unstarted(run_dir)
        exc.run_dir = run_dir if resume else None
        raise
    # a fine-tune on other episodes would otherwise shift the observation scaling under the loaded policy
    venv.training = not cfg.train.freeze_normalization
    # from the config, not from the checkpoint: a fine-tune may anneal (or stop annealing) a loaded run
    model.lr_schedule = (FloatSchedule(cfg.ppo.learning_rate) if lr_final is None else
                         LinearDecay(cfg.ppo.learning_rate, lr_final, lr_start, total))
    model.set_logger(_logger(run_dir, model.num_timesteps if resume else 0))
    eval_every = cfg.train.eval_every
    curriculum = CurriculumCallback(total, cfg.curriculum)
    bar = progress_bar and sys.stdout.isatty()  # a log file gets lines instead (ProgressLines)
    evals = BenchmarkEvalCallback(run_dir, eval_every, cfg.train.eval_rollouts, cfg.env.actuation) if eval_every > 0 else None
    callbacks = CallbackList([
        curriculum,
        RewardTermsCallback(),
        # before the evaluations: its clock starts ahead of the one at step 0, whose time it leaves out of the rate
        ProgressLines(total, curriculum, run_dir, evals=evals, plan=work, lines=progress_bar and not bar,
                      announce=progress_bar, setup=work.setup),
        AtomicCheckpointCallback(cfg.train.checkpoint_every, run_dir),
        *([evals] if evals is not None else []),
        *(extra_callbacks or []),
    ])
    remaining = total - model.num_timesteps
    try:
        if remaining > 0:
            model.learn(remaining, callback=callbacks, reset_num_timesteps=not resume, progress_bar=bar)
        save_model(model, venv, run_dir / "final_model.zip", run_dir / f"vecnormalize{STATS_SUFFIX}")
        # the last step as a checkpoint too: selections name checkpoints by their steps, and a run's last step is
        # rarely a multiple of checkpoint_every (a final step that is not would otherwise be copied there by hand)
        if not (run_dir / "checkpoints" / f"model_{model.num_timesteps}_steps.zip").is_file():
            save_checkpoint(model, venv, run_dir, model.num_timesteps)
    except (KeyboardInterrupt, WorkerDied) as exc:
        # the learner's state is intact when an env worker dies: keep it, so that --resume goes on from here
        save_checkpoint(model, venv, run_dir, model.num_timesteps)
        exc.run_dir = run_dir  # for the command line's message
        raise
    finally:
        close_promptly(venv)  # the signal may have come in the middle of a step
    return run_dir
