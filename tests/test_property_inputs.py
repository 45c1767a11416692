"""Property tests over the inputs a user writes: any value at any key of the hyperparameters schema, any YAML text,
any search space and any number given to a numeric option is either accepted as the schema says or refused with
one line, never a traceback (issue 47)."""

from __future__ import annotations

import math

import pytest
import yaml
from g1fall_cli.main import app
from typer.testing import CliRunner

pytest.importorskip("hypothesis", reason="hypothesis (the dev extra) is not installed")
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from g1fall.learn import config as config_mod
from g1fall.learn import tune as tune_mod
from g1fall.sim.assets import MAX_YAML_DEPTH, parse_yaml

runner = CliRunner()


def _leaves(schema: dict, prefix: str = "") -> list[str]:
    out = []
    for key, sub in schema.items():
        out += _leaves(sub, f"{prefix}{key}.") if isinstance(sub, dict) else [f"{prefix}{key}"]
    return out


KEYS = _leaves(config_mod.SCHEMA)
SCALARS = (st.none() | st.booleans() | st.integers(min_value=-10**20, max_value=10**20)
           | st.floats(allow_nan=True, allow_infinity=True) | st.text(max_size=8))
VALUES = st.recursive(SCALARS, lambda inner: st.lists(inner, max_size=4)
                      | st.dictionaries(st.text(max_size=6), inner, max_size=3), max_leaves=8)


def _set(block: dict, key: str, value) -> dict:
    node = block
    parts = key.split(".")
    for part in parts[:-1]:
        node = node.setdefault(part, {})
    node[parts[-1]] = value
    return block


def _holds_its_ranges(cfg: config_mod.TrainConfig) -> None:
    """What an accepted config guarantees: every number inside RANGES, a bounded rollout, the event in the episode."""
    d = cfg.to_dict()
    for key in config_mod.RANGES:
        node = config_mod._lookup(d, key)
        for v in node if isinstance(node, list) else [] if node is None else [node]:
            assert config_mod.out_of_range(key, v) is None, (key, v)
    assert cfg.n_envs * cfg.ppo.n_steps <= config_mod.MAX_ROLLOUT
    assert cfg.curriculum.event_time[1] < cfg.env.episode_seconds
    assert all(isinstance(v, int) for v in cfg.curriculum.latency_steps)
    arch = cfg.policy_kwargs.net_arch  # a file may give pi or vf alone
    sizes = [*arch.get("pi", []), *arch.get("vf", []), *cfg.policy_kwargs.encoder_arch]
    assert all(isinstance(v, int) and 1 <= v <= config_mod.MAX_LAYER for v in sizes)


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(key=st.sampled_from(KEYS), value=VALUES)
def test_any_value_at_any_key_is_accepted_within_its_ranges_or_one_config_error(key, value):
    try:
        cfg = config_mod.parse(_set({}, key, value))
    except config_mod.ConfigError as exc:
        assert "\n" not in str(exc) and str(exc)
        return
    _holds_its_ranges(cfg)
    assert config_mod.parse(cfg.to_dict()) == cfg  # what a run's config.yml holds reads back the same


@settings(max_examples=100, deadline=None)
@given(n_envs=st.integers(-5, 5000), n_steps=st.integers(-5, 10**6), low=st.floats(-1, 100), width=st.floats(0, 10))
def test_sizes_and_the_event_across_keys(n_envs, n_steps, low, width):
    block = {"n_envs": n_envs, "ppo": {"n_steps": n_steps}, "curriculum": {"event_time": [low, low + width]}}
    try:
        cfg = config_mod.parse(block)
    except config_mod.ConfigError as exc:
        assert "\n" not in str(exc)
        return
    _holds_its_ranges(cfg)


@settings(max_examples=300, deadline=None)
@given(parts=st.lists(st.sampled_from(list("ab: -[]{},&*<>!#'\"\n\t01.e") + ["  ", "- ", "<<: ", "1: "]),
                     max_size=40))
def test_any_yaml_text_is_read_or_refused_as_yaml(parts):
    try:
        parse_yaml("".join(parts))
    except yaml.YAMLError as exc:
        assert str(exc)


MAPPINGS = st.recursive(st.none() | st.integers() | st.text(max_size=4) | st.floats(allow_nan=False),
                        lambda inner: st.lists(inner, max_size=3) | st.dictionaries(
                            st.text(alphabet="abcxyz_", min_size=1, max_size=5), inner, max_size=3), max_leaves=12)


def _depth(node) -> int:
    if isinstance(node, dict):
        return 1 + max((_depth(v) for v in node.values()), default=0)
    if isinstance(node, list):
        return 1 + max((_depth(v) for v in node), default=0)
    return 1


@settings(max_examples=200, deadline=None)
@given(data=MAPPINGS)
def test_plain_yaml_reads_as_pyyaml_reads_it(data):
    """What g1fall writes (yaml.safe_dump: no anchors for distinct values, string keys) reads back as PyYAML's
    safe loader reads it, within the depth limit."""
    text = yaml.safe_dump(data)
    if _depth(data) <= MAX_YAML_DEPTH:
        assert parse_yaml(text) == yaml.safe_load(text)


RANGE_VALUES = st.one_of(st.integers(-10**6, 10**6), st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=3))


@settings(max_examples=200, deadline=None)
@given(name=st.sampled_from(sorted(config_mod.SCHEMA["ppo"])), low=RANGE_VALUES, high=RANGE_VALUES)
def test_any_ppo_range_of_a_space_is_one_ppo_accepts_or_one_tune_error(name, low, high, tmp_path_factory):
    path = tmp_path_factory.mktemp("space") / "space.yml"
    path.write_text(yaml.safe_dump({"ppo": {name: [low, high]}}))
    try:
        space = tune_mod.load_space(path)
    except tune_mod.TuneError as exc:
        assert "\n" not in str(exc)
        return
    lo, hi = space.ppo[name]
    for v in (lo, hi):  # every value a trial may draw, PPO's schema accepts
        assert math.isfinite(v) and config_mod.out_of_range(f"ppo.{name}", v) is None
        assert not (name in tune_mod.PPO_INTS and not isinstance(v, int))


@settings(max_examples=200, deadline=None)
@given(name=st.text(max_size=120))
def test_a_study_name_never_leaves_its_folder(name, tmp_path_factory):
    try:
        tune_mod.check_study_name(name)
    except tune_mod.TuneError as exc:
        assert "\n" not in str(exc)
        return
    root = tmp_path_factory.getbasetemp() / "logs"
    folder = (root / "tune" / name).resolve()
    assert folder.parent == (root / "tune").resolve() and len(name.encode()) <= 100


# (command, option, lowest accepted, highest accepted): every bounded numeric option the commands check before
# any work; a value outside is refused in one line naming the option
INT_OPTIONS = [
    ("evaluate", "--rollouts", 1, 10_000), ("evaluate", "--seed", 0, 2**32 - 1), ("evaluate", "--workers", 0, 256),
    ("deploy-sim", "--rollouts", 1, 10_000), ("deploy-sim", "--seed", 0, 2**32 - 1),
    ("detector", "--rollouts", 1, 10_000), ("render", "--rollout", 0, 9_999), ("render", "--fps", 1, 50),
    ("render", "--width", 16, 1920), ("render", "--height", 16, 1080), ("render", "--seed", 0, 2**32 - 1),
    ("tune", "--trials", 1, 10_000), ("tune", "--n-jobs", 1, 256), ("tune", "--seed", 0, 2**32 - 1),
    ("train", "--timesteps", 1, 10_000_000_000), ("train", "--n-envs", 1, 1024), ("train", "--seed", 0, 2**32 - 1),
]
FLOAT_OPTIONS = [
    ("render", "--seconds", 0.0, 30.0, False), ("render", "--before", 0.0, 1.0, True),
    ("detector", "--minutes", 0.0, 1440.0, False), ("evaluate", "--window", 1.0, 20.0, True),
    ("evaluate", "--push-duration", 0.0, 2.0, False),
]


def _refused(command: str, option: str, text: str) -> None:
    result = runner.invoke(app, [command, option, text])
    lines = [line for line in result.output.splitlines() if line.strip()]
    assert result.exit_code == 2 and len(lines) == 1, result.output
    assert lines[0].startswith(("error: bad " + option, "error: bad " + option[2:].replace("-", " "))), lines[0]


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(case=st.sampled_from(INT_OPTIONS), data=st.data())
def test_an_int_option_outside_its_bounds_is_one_line(case, data, tmp_path, monkeypatch):
    command, option, low, high = case
    value = data.draw(st.integers(max_value=low - 1) | st.integers(min_value=high + 1), label="value")
    monkeypatch.chdir(tmp_path)
    _refused(command, option, str(value))
    assert not list(tmp_path.iterdir())


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(case=st.sampled_from(FLOAT_OPTIONS), data=st.data())
def test_a_float_option_outside_its_bounds_is_one_line(case, data, tmp_path, monkeypatch):
    command, option, low, high, low_ok = case
    below = st.floats(max_value=low, exclude_max=low_ok, allow_nan=False)
    value = data.draw(below | st.floats(min_value=high, exclude_min=True) | st.just(math.nan), label="value")
    monkeypatch.chdir(tmp_path)
    _refused(command, option, repr(value))
    assert not list(tmp_path.iterdir())


BOUNDS = [(c, o, h) for c, o, _, h in INT_OPTIONS] + [(c, o, h) for c, o, _, h, _ in FLOAT_OPTIONS]


@pytest.mark.parametrize("command, option, high", BOUNDS)
def test_each_upper_bound_is_in_the_help(command, option, high):
    """The bound a user meets is the one the option's --help line shows."""
    rows = runner.invoke(app, [command, "--help"]).output.splitlines()
    start = next(i for i, x in enumerate(rows) if f" {option} " in x)
    end = next(i for i in range(start + 1, len(rows)) if rows[i].lstrip("│ ").startswith(("-", "╰")))
    text = " ".join(" ".join(x.strip("│ ") for x in rows[start:end]).split())  # the option's wrapped help
    shown = {f"{high:g}"} if isinstance(high, float) else {str(high), f"{high:,}", f"below {high + 1:,}"}
    if high == 2**32 - 1:
        shown = {"2^32 - 1"}
    assert any(s in text for s in shown), text
