"""The benchmark's push model (README, "Push model"): the default push makes DPC fall without turning it
upside down, ``inverted_rate`` is reported, and training pushes follow the benchmark's push."""

import csv
import json
from pathlib import Path

import numpy as np
import yaml

from g1fall.bench.benchmark import AlgorithmSpec, evaluate
from g1fall.bench.scenarios import DEFAULT_PUSH_DURATION, DEFAULT_PUSH_PROFILE, Config, find_config
from g1fall.learn.curriculum import CurriculumConfig
from g1fall.learn.env import EnvConfig, G1FallEnv

ROOT = Path(__file__).resolve().parent.parent


def test_default_push_is_a_0_1_s_half_sine():
    assert (DEFAULT_PUSH_DURATION, DEFAULT_PUSH_PROFILE) == (0.1, "half-sine")
    cfg = find_config("walk-push", "750N_0deg_head_0.75mps")
    assert (cfg.push_duration, cfg.push_profile) == (0.1, "half-sine")
    # walk-break has no push: its seeds do not move with the push model
    a, b = Config("walk-break", broken="left_knee"), Config("walk-break", broken="left_knee", push_duration=0.2,
                                                             push_profile="constant")
    assert a.seed(0, 0).generate_state(2).tolist() == b.seed(0, 0).generate_state(2).tolist()


def test_default_push_fells_dpc_without_inverting_and_the_old_one_inverts(tmp_path):
    # the strongest pushes of each grid at the head, where the old 0.2 s constant push somersaulted DPC
    cfgs = [find_config("stance-push", "750N_90deg_head"), find_config("walk-push", "750N_180deg_head_0.4mps")]
    dpc = [AlgorithmSpec("dpc")]
    s = evaluate(cfgs, dpc, 1, seed=0, out=tmp_path / "new", workers=1)
    for scenario in ("stance-push", "walk-push"):
        assert s[scenario]["dpc"]["fall_rate"] == 1.0
        assert s[scenario]["dpc"]["inverted_rate"] == 0.0
    old = [Config(**{**c.__dict__, "push_duration": 0.2, "push_profile": "constant"}) for c in cfgs[:1]]
    s_old = evaluate(old, dpc, 1, seed=0, out=tmp_path / "old", workers=1)
    assert s_old["stance-push"]["dpc"]["fall_rate"] == 1.0 and s_old["stance-push"]["dpc"]["inverted_rate"] == 1.0
    rows = list(csv.DictReader(open(tmp_path / "old" / "configs.csv")))
    assert rows[0]["inverted_rate"] == "1"
    run = json.loads((tmp_path / "new" / "run.json").read_text())
    assert (run["push_duration"], run["push_profile"]) == (0.1, "half-sine")


def test_training_pushes_follow_the_benchmark_push():
    c = CurriculumConfig()
    assert c.push_profile == DEFAULT_PUSH_PROFILE
    assert c.push_duration[0] < DEFAULT_PUSH_DURATION < c.push_duration[1]
    for name in ("ppo.yml", "paper.yml"):
        block = next(iter(yaml.safe_load((ROOT / "hyperparams" / name).read_text()).values()))
        assert tuple(block["curriculum"]["push_duration"]) == c.push_duration, name
        assert block["curriculum"].get("push_profile", DEFAULT_PUSH_PROFILE) == DEFAULT_PUSH_PROFILE, name


def test_env_pushes_with_the_curriculum_profile():
    env = G1FallEnv(EnvConfig(walker_bank_seconds=1.0), seed=0)
    env.cfg.curriculum.break_prob = 0.0
    env.cfg.curriculum.walk_start_prob = 0.0
    calls = []
    real = env.world.push
    env.world.push = lambda *a, **k: calls.append((a, k)) or real(*a, **k)
    env.reset(seed=2)
    for _ in range(env.event_tick + 1):
        env.step(np.zeros(29, dtype=np.float32))
    (args, kwargs), = calls
    profile = kwargs.get("profile", args[4] if len(args) > 4 else "constant")
    assert profile == DEFAULT_PUSH_PROFILE
    assert env.cfg.curriculum.push_duration[0] <= args[3] <= env.cfg.curriculum.push_duration[1]
