"""The typed training config: one set of defaults, YAML files over them, old run folders' configs still readable."""

from __future__ import annotations

import dataclasses
import inspect
from pathlib import Path

import pytest
import yaml

from g1fall.contract import Actuation
from g1fall.learn import config as config_mod
from g1fall.learn.algo import FallPPO, LCPParams, ROAParams
from g1fall.learn.config import ConfigError, TrainConfig
from g1fall.learn.curriculum import CurriculumConfig
from g1fall.learn.env import EnvConfig
from g1fall.sim.assets import HYPERPARAMS_DIR


def test_the_defaults_are_the_papers_recipe():
    """hyperparams/paper.yml spells out every key; it must say exactly what the code defaults are."""
    assert config_mod.load(HYPERPARAMS_DIR / "paper.yml") == TrainConfig()


def test_a_file_that_leaves_keys_out_gets_the_defaults(tmp_path):
    path = tmp_path / "short.yml"
    path.write_text(yaml.safe_dump({"G1Fall-v0": {"n_envs": 8, "env": {"crouch": 1.2}, "roa": {"lambda_end": 0.2}}}))
    cfg = config_mod.load(path)
    assert cfg.n_envs == 8 and cfg.env.crouch == 1.2 and cfg.roa.lambda_end == 0.2
    assert cfg.roa.delay == ROAParams.delay and cfg.ppo == TrainConfig().ppo
    assert cfg.env.actuation == Actuation(crouch=1.2)
    assert cfg.curriculum == CurriculumConfig()
    assert isinstance(cfg.curriculum.friction, tuple)  # YAML lists become the dataclass's ranges


def test_the_shipped_recipe_sets_every_key_and_round_trips():
    """ppo.yml is a complete recipe (no key left to a default), and a run's config.yml (to_dict) reads back to the
    same config."""
    cfg = config_mod.load()
    raw = yaml.safe_load(config_mod.DEFAULT_FILE.read_text())["G1Fall-v0"]

    def keys(node, prefix=""):
        return {f"{prefix}{k}" for k in node} | {x for k, v in node.items() if isinstance(v, dict) and k not in (
            "reward_weights", "net_arch") for x in keys(v, f"{prefix}{k}.")}

    assert keys(cfg.to_dict()) == keys(raw)
    assert config_mod.parse(cfg.to_dict()) == cfg


def test_defaults_live_in_one_place():
    """FallPPO's ROA/LCP arguments default to the config's sections, and the env section to the env's and the
    action contract's own defaults: no second copy to drift."""
    params = inspect.signature(FallPPO.__init__).parameters
    assert params["roa_lambda_end"].default == ROAParams().lambda_end
    assert params["estimate_every"].default == ROAParams().estimate_every
    assert params["lcp_coef"].default == LCPParams().coef
    env = TrainConfig().env
    assert env.actuation == Actuation() and env.episode_seconds == EnvConfig().episode_seconds
    assert TrainConfig().env_config().reward_weights == EnvConfig().reward_weights


@pytest.mark.parametrize("block, message", [
    ({"n_envs": 0}, "bad G1Fall-v0.n_envs 0; accepted: a number >= 1"),
    ({"roa": {"delay": 2.0}}, "bad G1Fall-v0.roa.delay 2.0; accepted: a number >= 0 and <= 1"),
    ({"policy_kwargs": {"activation_fn": "gelu"}}, "unknown activation_fn 'gelu'; accepted: elu, relu, tanh"),
    ({"curriculum": {"push_profile": "constant"}}, "unknown key 'G1Fall-v0.curriculum.push_profile'"),
    ({"n_workers": "two"}, "G1Fall-v0.n_workers: expected int, got 'two'"),
    ({"env": {"ankle_contact_weight": -0.5}}, "bad G1Fall-v0.env.ankle_contact_weight -0.5; accepted: a number >= 0"),
    ({"env": {"wrist_contact_weight": -1}}, "bad G1Fall-v0.env.wrist_contact_weight -1; accepted: a number >= 0"),
    ({"curriculum": {"push_force": [900, 800]}}, "bad G1Fall-v0.curriculum.push_force [900, 800]; accepted: a range"),
    ({"curriculum": {"push_force": [-1, 800]}}, "bad G1Fall-v0.curriculum.push_force [-1, 800]; accepted: a number >= 0 "
                                                "and <= 5000"),
    ({"break_reward_weights": {"peak": 0.0}}, "unknown key 'G1Fall-v0.break_reward_weights.peak'; accepted: "
                                              "root_velocity"),
])
def test_bad_values_are_one_line_config_errors(block, message):
    with pytest.raises(ConfigError) as err:
        config_mod.parse(block)
    assert message in str(err.value) and "\n" not in str(err.value)


RUN_CONFIGS = Path(__file__).resolve().parent / "data" / "run_configs"


def test_run_configs_of_every_older_schema_still_load():
    """A run folder's config.yml is what resume and export read. ``tests/data/run_configs/`` holds one config.yml
    written by each older version of the schema (one per set of keys the project's training runs wrote, the shipped
    lineage's three among them): each loads under today's schema, takes today's defaults for the keys it lacks and
    round-trips."""
    files = sorted(RUN_CONFIGS.glob("*.yml"))
    assert len(files) == 14
    assert len({frozenset(_keys(yaml.safe_load(f.read_text())["G1Fall-v0"])) for f in files}) == len(files)
    for path in files:
        cfg = config_mod.load(path)
        assert dataclasses.is_dataclass(cfg) and cfg.n_timesteps > 0, path.name
        assert config_mod.parse(cfg.to_dict()) == cfg, path.name


def _keys(node: dict, prefix: str = "") -> set[str]:
    return {f"{prefix}{k}" for k in node} | {x for k, v in node.items() if isinstance(v, dict) and k not in (
        "reward_weights", "net_arch") for x in _keys(v, f"{prefix}{k}.")}
