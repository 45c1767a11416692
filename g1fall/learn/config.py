"""Training hyperparameters: one typed config, its defaults, and YAML files that override them.

:class:`TrainConfig` is the only place a training default is written: its sections are the dataclasses of the
modules they configure (:class:`~g1fall.learn.policy.PolicyParams`, :class:`~g1fall.learn.algo.ROAParams`,
:class:`~g1fall.learn.curriculum.CurriculumConfig`, ...), whose defaults those modules use themselves. The defaults are the paper's recipe; ``hyperparams/ppo.yml`` (the shipped
recipe) and ``hyperparams/paper.yml`` set every key explicitly, rl-zoo3 style (one block per env id), and a key a
file leaves out takes its default.

An unknown key or a value of the wrong type is a :class:`ConfigError` whose one-line message names the key path and
the accepted keys, type or range.
"""

from __future__ import annotations

import copy
import dataclasses
import math
import typing
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import yaml

from g1fall.bench.scenarios import MAX_FORCE
from g1fall.contract import Actuation
from g1fall.learn import ENV_ID, rewards
from g1fall.learn.algo import LCP_PATHS, LCPParams, ROAParams
from g1fall.learn.curriculum import CurriculumConfig
from g1fall.learn.env import EnvConfig, gate_late_takeovers
from g1fall.learn.policy import ACTIVATION_FNS, PolicyParams
from g1fall.learn.recurrent import RecurrentParams
from g1fall.sim.assets import HYPERPARAMS_DIR, read_yaml

DEFAULT_FILE = HYPERPARAMS_DIR / "ppo.yml"
ACTIVATIONS = tuple(ACTIVATION_FNS)
VEC_ENVS = ("shared", "subproc", "dummy")
# fall_ppo: FallPPO (ROA, the history, LCP); recurrent_ppo: sb3-contrib's RecurrentPPO, an LSTM on the current
# observation (g1fall.learn.recurrent)
ALGOS = ("fall_ppo", "recurrent_ppo")


class ConfigError(ValueError):
    """A bad hyperparameters file; the message is one line."""


@dataclass
class PPOParams:
    """``ppo:``: SB3 PPO's arguments (our defaults, not SB3's)."""

    learning_rate: float = 1e-4  # 3e-4 moved the policy too far per update (KL 0.1-0.17)
    n_steps: int = 256  # per env
    batch_size: int = 1024
    n_epochs: int = 5
    gamma: float = 0.99
    gae_lambda: float = 0.95
    clip_range: float = 0.2
    ent_coef: float = 0.0
    vf_coef: float = 0.5
    max_grad_norm: float = 1.0
    target_kl: float = 0.03


@dataclass
class NormalizeParams:
    """``normalize:``: SB3 VecNormalize over the observation keys, and the reward."""

    norm_obs: bool = True
    norm_reward: bool = True
    clip_obs: float = 10.0
    clip_reward: float = 10.0


@dataclass
class EnvParams:
    """``env:``: the episode and the action → PD mapping (:class:`~g1fall.contract.Actuation`)."""

    episode_seconds: float = EnvConfig.episode_seconds
    action_scale: float = Actuation.action_scale
    pd_gain_scale: float = Actuation.pd_gain_scale
    leg_gain_scale: float = Actuation.leg_gain_scale
    crouch: float = Actuation.crouch
    leg_gain_max: float = Actuation.leg_gain_max
    hold_window: int = 0  # ticks (Actuation.hold_window)
    walker_bank_seconds: float = EnvConfig.walker_bank_seconds
    ankle_contact_weight: float = EnvConfig.ankle_contact_weight
    wrist_contact_weight: float = EnvConfig.wrist_contact_weight

    @property
    def actuation(self) -> Actuation:
        return Actuation(self.action_scale, self.pd_gain_scale, self.leg_gain_scale, self.crouch, self.leg_gain_max,
                         float(self.hold_window))


@dataclass
class RunParams:
    """``train:``: checkpoints, the selection evaluation and threads."""

    checkpoint_every: int = 500_000  # env steps
    eval_every: int = 250_000  # env steps; damage metrics on the training selection subset (0: off)
    eval_rollouts: int = 4
    torch_threads: int = 1  # during collection (more threads only slow small batches)
    learner_threads: int = 0  # during the update, when the envs idle: 0 = one per core
    freeze_normalization: bool = False  # VecNormalize's statistics stay as started or loaded (for fine-tunes)
    # the learning rate falls linearly from ppo.learning_rate at env step lr_anneal_start to lr_final at
    # n_timesteps (None: constant); a train setting, so a fine-tune may anneal a run trained at a constant rate
    lr_final: float | None = None
    lr_anneal_start: int = 0


WEIGHTS_SCHEMA = {name: float for name in rewards.TERMS}  # reward_weights, break_reward_weights: term -> weight


@dataclass
class TrainConfig:
    """One ``G1Fall-v0:`` block, resolved: every key has its value."""

    algo: str = "fall_ppo"  # a name of ALGOS
    n_envs: int = 16
    n_timesteps: int = 20_000_000
    vec_env: str = "shared"  # shared | subproc | dummy (g1fall.learn.train.make_vec_env)
    n_workers: int | None = None  # processes of the shared vec env (None: one per core beside the main process)
    policy_kwargs: PolicyParams = field(default_factory=PolicyParams)
    ppo: PPOParams = field(default_factory=PPOParams)
    roa: ROAParams = field(default_factory=ROAParams)
    lcp: LCPParams = field(default_factory=LCPParams)
    recurrent: RecurrentParams = field(default_factory=RecurrentParams)  # algo recurrent_ppo's LSTM
    normalize: NormalizeParams = field(default_factory=NormalizeParams)
    env: EnvParams = field(default_factory=EnvParams)
    reward_weights: dict[str, float] = field(default_factory=lambda: dict(rewards.PAPER_WEIGHTS),
                                             metadata={"schema": WEIGHTS_SCHEMA})
    # weights that replace reward_weights' in actuator-failure episodes (a term left out keeps its weight there)
    break_reward_weights: dict[str, float] = field(default_factory=dict,
                                                   metadata={"schema": WEIGHTS_SCHEMA})
    curriculum: CurriculumConfig = field(default_factory=CurriculumConfig)
    train: RunParams = field(default_factory=RunParams)

    def to_dict(self) -> dict:
        """The YAML form (what a run's config.yml holds): tuples as lists, every key a YAML key (an unset
        optional one, e.g. ``n_workers: None``, left out)."""
        out = dataclasses.asdict(self)
        for name in NOT_IN_YAML[CurriculumConfig]:
            out["curriculum"].pop(name)
        return _lists(out)

    def env_config(self) -> EnvConfig:
        """What every training env is built from."""
        return EnvConfig(episode_seconds=self.env.episode_seconds, actuation=self.env.actuation,
                         walker_bank_seconds=self.env.walker_bank_seconds,
                         ankle_contact_weight=self.env.ankle_contact_weight,
                         wrist_contact_weight=self.env.wrist_contact_weight, reward_weights=dict(self.reward_weights),
                         break_reward_weights=dict(self.break_reward_weights),
                         curriculum=copy.deepcopy(self.curriculum))


NOT_IN_YAML: dict[type, set[str]] = {CurriculumConfig: {"push_profile"}}  # follows the benchmark's push profile


def _lists(node: Any) -> Any:
    if isinstance(node, dict):
        return {k: _lists(v) for k, v in node.items() if v is not None}
    if isinstance(node, (list, tuple)):
        return [_lists(v) for v in node]
    return node


# ---------------------------------------------------------------------------- the schema, from the dataclasses
_RANGE = "range"  # a list of two numbers [low, high]
_INT_RANGE = "int range"  # a list of two integers [low, high]
_SIZES = "sizes"  # a list of layer sizes (list[int]): each an integer 1..MAX_LAYER, at most MAX_LAYERS of them
MAX_LAYER, MAX_LAYERS = 4096, 8


def _schema(cls: type) -> dict[str, Any]:
    """key -> type (or a nested schema) of a config dataclass; float accepts ints."""
    hints = typing.get_type_hints(cls)
    out: dict[str, Any] = {}
    for f in fields(cls):
        if f.name in NOT_IN_YAML.get(cls, ()):
            continue
        hint = hints[f.name]
        origin, args = typing.get_origin(hint), typing.get_args(hint)
        if "schema" in f.metadata:  # a mapping of fixed keys: its values typed as the hint's value type says
            sizes = origin is dict and args[1] == list[int]
            out[f.name] = {k: _SIZES if sizes else v for k, v in f.metadata["schema"].items()}
        elif dataclasses.is_dataclass(hint):
            out[f.name] = _schema(hint)
        elif origin is tuple:
            out[f.name] = _INT_RANGE if args[0] is int else _RANGE
        elif hint == list[int]:
            out[f.name] = _SIZES
        elif origin in (list, dict):
            out[f.name] = origin
        elif type(None) in args:  # X | None: the YAML gives X
            out[f.name] = next(a for a in args if a is not type(None))
        else:
            out[f.name] = hint
    return out


SCHEMA: dict[str, Any] = _schema(TrainConfig)


def _is_int(v: Any) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _check(node: Any, schema: Any, path: str) -> None:
    if isinstance(schema, dict):
        if not isinstance(node, dict):
            raise ConfigError(f"{path}: expected a mapping, got {node!r}")
        for key, value in node.items():
            if key not in schema:
                raise ConfigError(f"unknown key '{path}.{key}'; accepted: {', '.join(schema)}")
            _check(value, schema[key], f"{path}.{key}")
        return
    if schema == _SIZES:
        ok = isinstance(node, (list, tuple)) and len(node) <= MAX_LAYERS and all(
            _is_int(v) and 1 <= v <= MAX_LAYER for v in node)
        if not ok:
            raise ConfigError(f"bad {path} {node!r}; accepted: a list of at most {MAX_LAYERS} layer sizes, each an "
                              f"integer 1..{MAX_LAYER}")
        return
    if schema == _INT_RANGE:
        if not (isinstance(node, (list, tuple)) and len(node) == 2 and all(_is_int(v) for v in node)
                and node[0] <= node[1]):
            raise ConfigError(f"bad {path} {node!r}; accepted: a range [low, high] of integers, low <= high")
        return
    if schema == _RANGE:
        ok = isinstance(node, (list, tuple)) and len(node) == 2 and all(
            isinstance(v, (int, float)) and not isinstance(v, bool) for v in node)
        if not ok:
            raise ConfigError(f"{path}: expected a range [low, high], got {node!r}")
        if not all(math.isfinite(v) for v in node) or node[0] > node[1]:
            raise ConfigError(f"bad {path} {list(node)!r}; accepted: a range [low, high] of finite numbers, "
                              "low <= high")
        return
    if schema is float:
        ok = isinstance(node, (int, float)) and not isinstance(node, bool)
        if ok and not math.isfinite(node):
            raise ConfigError(f"bad {path} {node!r}; accepted: a finite number")
    elif schema is int:
        ok = isinstance(node, int) and not isinstance(node, bool)
    else:
        ok = isinstance(node, schema)
    if not ok:
        raise ConfigError(f"{path}: expected {schema.__name__}, got {node!r}")


# Upper bounds on sizes: each far above any recipe, so that a typo fails here in one line instead of exhausting memory
# or time in training. MAX_ENVS is also train --n-envs' bound; a rollout of n_envs x ppo.n_steps samples of ~4.2 KB
# (the observation dict in float32) is at most MAX_ROLLOUT samples, ~1.1 GB (MAX_ENVS envs of ppo.yml's 256 steps)
MAX_ENVS = 1024
MAX_ROLLOUT = 262_144
MAX_TIMESTEPS = 10_000_000_000  # 500 runs of the paper's 20M steps
MAX_THREADS = 256
MAX_EVAL_ROLLOUTS = 1000
# the crouch's depth: the knee target (default 0.669 rad + crouch) stays inside the knee's range [-0.087, 2.88] rad
CROUCH_RANGE = (-0.75, 2.2)
MAX_GAIN_SCALE = 100.0
MAX_LATENCY_STEPS = 40  # physics steps: 0.2 s
# value ranges beyond the types: key path -> (low, high, whether low itself is allowed), None = unbounded
_POSITIVE, _NON_NEGATIVE, _UNIT, _AT_LEAST_ONE = (0, None, False), (0, None, True), (0, 1, True), (1, None, True)
_THREADS = (1, MAX_THREADS, True)
_GAIN = (0, MAX_GAIN_SCALE, False)
RANGES: dict[str, tuple[float, float | None, bool]] = {
    "n_envs": (1, MAX_ENVS, True), "n_timesteps": (1, MAX_TIMESTEPS, True), "n_workers": (1, MAX_ENVS, True),
    "policy_kwargs.latent_dim": (1, MAX_LAYER, True), "policy_kwargs.log_std_init": (-20, 5, True),
    "ppo.learning_rate": _POSITIVE, "ppo.n_steps": (2, MAX_ROLLOUT, True),  # SB3: > 1
    "ppo.batch_size": (2, MAX_ROLLOUT, True),
    "ppo.n_epochs": (1, 1000, True), "ppo.gamma": (0, 1, False), "ppo.gae_lambda": _UNIT, "ppo.clip_range": _POSITIVE,
    "ppo.ent_coef": _NON_NEGATIVE, "ppo.vf_coef": _NON_NEGATIVE, "ppo.max_grad_norm": _POSITIVE,
    "ppo.target_kl": _POSITIVE,
    "roa.lambda_start": _NON_NEGATIVE, "roa.lambda_end": _NON_NEGATIVE, "roa.delay": _UNIT, "roa.ramp": _UNIT,
    "roa.adaptation_lr": _POSITIVE, "roa.estimate_every": _AT_LEAST_ONE,
    "lcp.coef": _NON_NEGATIVE, "lcp.subsample": (0, 1, False),
    "recurrent.lstm_hidden_size": (1, MAX_LAYER, True), "recurrent.n_lstm_layers": (1, MAX_LAYERS, True),
    "normalize.clip_obs": _POSITIVE, "normalize.clip_reward": _POSITIVE,
    "env.episode_seconds": (0, 60, False), "env.action_scale": (0, 10, False), "env.pd_gain_scale": _GAIN,
    "env.leg_gain_scale": _GAIN, "env.walker_bank_seconds": _POSITIVE, "env.ankle_contact_weight": _NON_NEGATIVE,
    "env.wrist_contact_weight": _NON_NEGATIVE,
    "env.leg_gain_max": (0, MAX_GAIN_SCALE, True), "env.hold_window": _NON_NEGATIVE,
    "env.crouch": (*CROUCH_RANGE, True),
    "curriculum.progress_fraction": (0, 1, False), "curriculum.break_prob": _UNIT, "curriculum.walk_start_prob": _UNIT,
    "curriculum.late_takeover_prob": _UNIT, "curriculum.late_takeover_max": _POSITIVE,
    "curriculum.push_duration": (0, 2, False), "curriculum.push_force": (0, MAX_FORCE, True),
    "curriculum.event_time": _NON_NEGATIVE,
    "curriculum.friction": _POSITIVE, "curriculum.gain_scale": _GAIN,
    "curriculum.latency_steps": (0, MAX_LATENCY_STEPS, True),
    "train.checkpoint_every": _AT_LEAST_ONE, "train.eval_every": _NON_NEGATIVE,
    "train.eval_rollouts": (1, MAX_EVAL_ROLLOUTS, True),
    "train.torch_threads": _THREADS, "train.learner_threads": (0, MAX_THREADS, True),
    "train.lr_final": _NON_NEGATIVE, "train.lr_anneal_start": _NON_NEGATIVE,
}
LATE_HOLDERS = ("walker", "dpc", "gate")  # curriculum.late_takeover_holder
CHOICES: dict[str, tuple[str, ...]] = {"algo": ALGOS, "policy_kwargs.activation_fn": ACTIVATIONS, "vec_env": VEC_ENVS,
                                       "curriculum.late_takeover_holder": LATE_HOLDERS, "lcp.path": LCP_PATHS}


def _number(v: float) -> str:
    return f"{int(v):,}" if float(v).is_integer() and abs(v) >= 10_000 else f"{v:g}"


def _accepted(low: float, high: float | None, low_ok: bool) -> str:
    lower = f">= {_number(low)}" if low_ok else f"> {_number(low)}"
    return f"a number {lower}" + (f" and <= {_number(high)}" if high is not None else "")


def out_of_range(key: str, value: float) -> str | None:
    """What :data:`RANGES` accepts for ``key`` (a dotted path, e.g. ``ppo.gamma``) when ``value`` is outside it
    (NaN included), else None: the tuning space holds its ranges to the same bounds."""
    if key not in RANGES:
        return None
    low, high, low_ok = RANGES[key]
    inside = (value >= low if low_ok else value > low) and (high is None or value <= high)
    return None if inside else _accepted(low, high, low_ok)


def _lookup(cfg: dict, key: str) -> Any:
    node: Any = cfg
    for part in key.split("."):
        node = node.get(part) if isinstance(node, dict) else None
    return node


def check_rollout(n_envs: int, n_steps: int, what: str = "n_envs x ppo.n_steps") -> None:
    """ConfigError for a rollout (``n_envs`` x ``n_steps`` samples) larger than :data:`MAX_ROLLOUT`."""
    if n_envs * n_steps > MAX_ROLLOUT:
        raise ConfigError(f"bad {what} {n_envs} x {n_steps} = {n_envs * n_steps:,} samples a rollout; accepted: at "
                          f"most {MAX_ROLLOUT:,} (~1.1 GB of rollout buffer)")


def _effective(cfg: dict, key: str, default: Any) -> Any:
    value = _lookup(cfg, key)
    return default if value is None else value


def validate(cfg: dict) -> dict:
    """Value checks beyond types: every number inside its range (:data:`RANGES`; a range [low, high] at both
    ends), every name one of its choices (:data:`CHOICES`), and the checks across keys: a rollout of at most
    :data:`MAX_ROLLOUT` samples, the event inside the episode."""
    for key, accepted in CHOICES.items():
        value = _lookup(cfg, key)
        if value is not None and value not in accepted:
            raise ConfigError(f"unknown {key.split('.')[-1]} '{value}'; accepted: {', '.join(accepted)}")
    for key in RANGES:
        node = _lookup(cfg, key)
        if node is None:
            continue
        for v in (node if isinstance(node, (list, tuple)) else [node]):
            if (accepted := out_of_range(key, v)) is not None:
                raise ConfigError(f"bad {ENV_ID}.{key} {node!r}; accepted: {accepted}")
    defaults = TrainConfig()
    check_rollout(_effective(cfg, "n_envs", defaults.n_envs), _effective(cfg, "ppo.n_steps", defaults.ppo.n_steps),
                  f"{ENV_ID}.n_envs x ppo.n_steps")
    episode = _effective(cfg, "env.episode_seconds", defaults.env.episode_seconds)
    event = _effective(cfg, "curriculum.event_time", defaults.curriculum.event_time)
    if event[1] >= episode:
        raise ConfigError(f"bad {ENV_ID}.curriculum.event_time {list(event)!r}; accepted: a range of seconds from "
                          f"the episode's start that ends before the episode does (env.episode_seconds {episode:g})")
    top, soft = _lookup(cfg, "env.leg_gain_max"), _lookup(cfg, "env.leg_gain_scale")
    soft = Actuation.leg_gain_scale if soft is None else soft
    if top and top < soft:
        raise ConfigError(f"bad {ENV_ID}.env.leg_gain_max {top!r}; accepted: 0 (no hold action) or a number "
                          f">= env.leg_gain_scale ({soft!r})")
    if _lookup(cfg, "env.hold_window") and not top:
        raise ConfigError(f"bad {ENV_ID}.env.hold_window {_lookup(cfg, 'env.hold_window')!r}; accepted: 0 without the "
                          "hold action (env.leg_gain_max 0)")
    if _lookup(cfg, "policy_kwargs.use_history") is False and _effective(cfg, "policy_kwargs.use_roa", True):
        raise ConfigError(f"bad {ENV_ID}.policy_kwargs.use_history false with use_roa true; accepted: use_history "
                          "false with use_roa false (the ROA actor reads the history through the adaptation module)")
    if _lookup(cfg, "algo") == "recurrent_ppo":
        # FallPPO's own switches: on, they would be read by nothing (the LSTM is the memory; the hold action's
        # masked log-probability is FallPPO's), and the LSTM has one path for the LCP penalty, the one that deploys
        for key, default, accepted, why in (
                ("policy_kwargs.use_roa", True, False, "FallPPO's; algo fall_ppo for it"),
                ("env.leg_gain_max", 0.0, 0, "FallPPO's; algo fall_ppo for it"),
                ("lcp.path", LCPParams.path, "deployed", "the LSTM's one path is the deployed one")):
            if (value := _effective(cfg, key, default)) != accepted:
                shown = str(value).lower() if isinstance(value, bool) else (
                    f"{value:g}" if isinstance(value, int | float) else str(value))
                raise ConfigError(f"bad {ENV_ID}.{key} {shown} with algo recurrent_ppo; accepted: "
                                  f"{str(accepted).lower()} ({why})")
    if _lookup(cfg, "curriculum.late_takeover_holder") == "gate":
        try:
            gate_late_takeovers()  # the gate file it trains on, read now rather than in a worker mid-run
        except ValueError as exc:
            raise ConfigError(str(exc)) from None
    return cfg


def _build(cls: type, node: dict) -> Any:
    """A config dataclass from a checked mapping; keys it leaves out keep their defaults."""
    hints = typing.get_type_hints(cls)
    values = {}
    for f in fields(cls):
        if f.name not in node:
            continue
        value, hint = node[f.name], hints[f.name]
        if dataclasses.is_dataclass(hint):
            value = _build(hint, value)
        elif typing.get_origin(hint) is tuple:
            value = tuple(value)
        elif hint is float:
            value = float(value)
        elif typing.get_origin(hint) is dict and typing.get_args(hint)[1] is float:
            value = {k: float(v) for k, v in value.items()}
        values[f.name] = copy.deepcopy(value)
    return cls(**values)


def parse(block: dict, where: str = ENV_ID) -> TrainConfig:
    """The :class:`TrainConfig` of one ``G1Fall-v0:`` mapping (checked: :class:`ConfigError`, one line)."""
    _check(block, SCHEMA, where)
    validate(block)
    return _build(TrainConfig, block)


def load(path: Path | str | None = None, env_id: str = ENV_ID) -> TrainConfig:
    """The config of ``env_id`` in ``path`` (default: hyperparams/ppo.yml)."""
    path = Path(path) if path else DEFAULT_FILE
    data = read_yaml(path, "hyperparameters file", ConfigError)
    if not isinstance(data, dict) or env_id not in data:
        keys = ", ".join(map(str, data)) if isinstance(data, dict) else "none"
        raise ConfigError(f"{path}: no block for env id '{env_id}'; found: {keys}")
    block = data[env_id]
    if block is None:  # "G1Fall-v0:" with nothing under it: every key at its default
        block = {}
    if not isinstance(block, dict):
        raise ConfigError(f"{path}: {env_id}: expected a mapping of hyperparameters (or nothing, for the defaults), "
                          f"got {block!r}")
    return parse(block, env_id)


def dump(cfg: TrainConfig, path: Path, env_id: str = ENV_ID, header: str = "") -> None:
    """``cfg`` as a hyperparams file (``header``: comment lines put first)."""
    path.write_text(header + yaml.safe_dump({env_id: cfg.to_dict()}, sort_keys=False))
