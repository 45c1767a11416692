"""Training hyperparameters from YAML (rl-zoo3 style: one block per env id), validated on load.

An unknown key or a value of the wrong type is a :class:`ConfigError` whose one-line message names the
key path and the accepted keys or type.
"""

from __future__ import annotations

import copy
import math
from dataclasses import fields
from pathlib import Path
from typing import Any

import yaml

from g1fall.learn import rewards
from g1fall.learn.curriculum import CurriculumConfig
from g1fall.sim.assets import HYPERPARAMS_DIR

ENV_ID = "G1Fall-v0"
DEFAULT_FILE = HYPERPARAMS_DIR / "ppo.yml"


class ConfigError(ValueError):
    """A bad hyperparameters file; the message is one line."""


# key -> type (or a nested schema). float accepts ints; lists of two numbers are ranges.
_RANGE = "range"
SCHEMA: dict[str, Any] = {
    "n_envs": int,
    "n_timesteps": int,
    "vec_env": str,  # shared | subproc | dummy (g1fall.learn.train.make_vec_env)
    "n_workers": int,  # worker processes of the shared vec env (default: one per core beside the main process)
    "policy_kwargs": {
        "net_arch": {"pi": list, "vf": list},
        "activation_fn": str,
        "log_std_init": float,
        "use_roa": bool,
        "latent_dim": int,
        "encoder_arch": list,
    },
    "ppo": {
        "learning_rate": float, "n_steps": int, "batch_size": int, "n_epochs": int, "gamma": float,
        "gae_lambda": float, "clip_range": float, "ent_coef": float, "vf_coef": float, "max_grad_norm": float,
        "target_kl": float,
    },
    "roa": {"enabled": bool, "lambda_start": float, "lambda_end": float, "delay": float, "ramp": float,
            "adaptation_lr": float, "estimate_every": int},
    "lcp": {"enabled": bool, "coef": float, "subsample": float},
    "normalize": {"norm_obs": bool, "norm_reward": bool, "clip_obs": float, "clip_reward": float},
    "env": {"episode_seconds": float, "action_scale": float, "pd_gain_scale": float, "leg_gain_scale": float,
            "crouch": float, "walker_bank_seconds": float},
    "reward_weights": {name: float for name in rewards.TERMS},
    "curriculum": {f.name: (bool if f.type == "bool" else _RANGE if "tuple" in str(f.type) else float)
                   for f in fields(CurriculumConfig)},
    "train": {"checkpoint_every": int, "eval_every": int, "eval_rollouts": int, "torch_threads": int,
              "learner_threads": int},
}
ACTIVATIONS = ("elu", "relu", "tanh")
VEC_ENVS = ("shared", "subproc", "dummy")


def _check(node: Any, schema: Any, path: str) -> None:
    if isinstance(schema, dict):
        if not isinstance(node, dict):
            raise ConfigError(f"{path}: expected a mapping, got {type(node).__name__}")
        for key, value in node.items():
            if key not in schema:
                raise ConfigError(f"unknown key '{path}.{key}'; accepted: {', '.join(schema)}")
            _check(value, schema[key], f"{path}.{key}")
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


def load(path: Path | str | None = None, env_id: str = ENV_ID) -> dict:
    """The validated config block of ``env_id`` from ``path`` (default: hyperparams/ppo.yml)."""
    path = Path(path) if path else DEFAULT_FILE
    if not path.is_file():
        raise ConfigError(f"hyperparameters file not found: {path}")
    try:
        data = yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        raise ConfigError(f"{path}: not valid YAML ({str(exc).splitlines()[0]})") from None
    if not isinstance(data, dict) or env_id not in data:
        keys = ", ".join(data) if isinstance(data, dict) else "none"
        raise ConfigError(f"{path}: no block for env id '{env_id}'; found: {keys}")
    cfg = data[env_id]
    _check(cfg, SCHEMA, env_id)
    return validate(copy.deepcopy(cfg))


# value ranges beyond the types: key path -> (low, high, whether low itself is allowed), None = unbounded
_POSITIVE, _NON_NEGATIVE, _UNIT, _AT_LEAST_ONE = (0, None, False), (0, None, True), (0, 1, True), (1, None, True)
RANGES: dict[str, tuple[float, float | None, bool]] = {
    "n_workers": _AT_LEAST_ONE,
    "ppo.learning_rate": _POSITIVE, "ppo.n_steps": (2, None, True), "ppo.batch_size": (2, None, True),  # SB3: > 1
    "ppo.n_epochs": _AT_LEAST_ONE, "ppo.gamma": (0, 1, False), "ppo.gae_lambda": _UNIT, "ppo.clip_range": _POSITIVE,
    "ppo.ent_coef": _NON_NEGATIVE, "ppo.vf_coef": _NON_NEGATIVE, "ppo.max_grad_norm": _POSITIVE,
    "ppo.target_kl": _POSITIVE,
    "roa.lambda_start": _NON_NEGATIVE, "roa.lambda_end": _NON_NEGATIVE, "roa.delay": _UNIT, "roa.ramp": _UNIT,
    "roa.adaptation_lr": _POSITIVE, "roa.estimate_every": _AT_LEAST_ONE,
    "lcp.coef": _NON_NEGATIVE,
    "normalize.clip_obs": _POSITIVE, "normalize.clip_reward": _POSITIVE,
    "env.episode_seconds": (0, 60, False), "env.action_scale": _POSITIVE, "env.pd_gain_scale": _POSITIVE,
    "env.leg_gain_scale": _POSITIVE, "env.walker_bank_seconds": _POSITIVE,
    "curriculum.progress_fraction": (0, 1, False), "curriculum.break_prob": _UNIT, "curriculum.walk_start_prob": _UNIT,
    "curriculum.push_duration": (0, 2, False), "curriculum.event_time": _NON_NEGATIVE,
    "curriculum.friction": _POSITIVE, "curriculum.gain_scale": _POSITIVE, "curriculum.latency_steps": _NON_NEGATIVE,
    "train.checkpoint_every": _AT_LEAST_ONE, "train.eval_every": _NON_NEGATIVE, "train.eval_rollouts": _AT_LEAST_ONE,
    "train.torch_threads": _AT_LEAST_ONE,
}


def _accepted(low: float, high: float | None, low_ok: bool) -> str:
    lower = f">= {low:g}" if low_ok else f"> {low:g}"
    return f"a number {lower}" + (f" and <= {high:g}" if high is not None else "")


def _check_ranges(cfg: dict) -> None:
    """Every value inside its range (:data:`RANGES`); a range [low, high] must lie inside it at both ends."""
    for key, (low, high, low_ok) in RANGES.items():
        node: Any = cfg
        for part in key.split("."):
            node = node.get(part) if isinstance(node, dict) else None
        if node is None:
            continue
        for v in (node if isinstance(node, (list, tuple)) else [node]):
            if (v < low if low_ok else v <= low) or (high is not None and v > high):
                raise ConfigError(f"bad {ENV_ID}.{key} {node!r}; accepted: {_accepted(low, high, low_ok)}")


def validate(cfg: dict) -> dict:
    """Value checks beyond types (ranges of numbers, names)."""
    pk = cfg.get("policy_kwargs", {})
    if pk.get("activation_fn", "elu") not in ACTIVATIONS:
        raise ConfigError(f"unknown activation_fn '{pk['activation_fn']}'; accepted: {', '.join(ACTIVATIONS)}")
    if cfg.get("vec_env", "shared") not in VEC_ENVS:
        raise ConfigError(f"unknown vec_env '{cfg['vec_env']}'; accepted: {', '.join(VEC_ENVS)}")
    for key in ("n_envs", "n_timesteps"):
        if key in cfg and cfg[key] <= 0:
            raise ConfigError(f"{key} must be >= 1, got {cfg[key]}")
    sub = cfg.get("lcp", {}).get("subsample", 1.0)
    if not 0 < sub <= 1:
        raise ConfigError(f"lcp.subsample must be in (0, 1], got {sub}")
    threads = cfg.get("train", {}).get("learner_threads", 1)
    if threads < 0:
        raise ConfigError(f"train.learner_threads must be >= 0 (0: one per core), got {threads}")
    _check_ranges(cfg)
    return cfg


def curriculum_config(cfg: dict) -> CurriculumConfig:
    values = {k: (tuple(v) if isinstance(v, list) else v) for k, v in cfg.get("curriculum", {}).items()}
    return CurriculumConfig(**values)


def dump(cfg: dict, path: Path, env_id: str = ENV_ID) -> None:
    path.write_text(yaml.safe_dump({env_id: cfg}, sort_keys=False))
