"""results/targets.py (issue #13's targets for the shipped policy, from the files ``g1fall evaluate`` writes): its
per-level and per-config figures on made-up rows, and which runs of a freshly evaluated folder it reads."""

from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def _results_script(name: str):
    """A script of ``results/`` (not a package) loaded as a module: the script under test."""
    import importlib.util

    spec = importlib.util.spec_from_file_location(name, ROOT / "results" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_targets_level_ratios_on_a_hand_made_grid():
    """results/targets.py's per-level figures on four made-up configs (two levels of one factor): ours' mean over a
    level's configs against the lowest other's mean, the share of the level's configs ours wins outright, and the
    algorithms left out (Baseline, for the pelvis + torso column)."""
    targets = _results_script("targets")
    values = {  # config: (force level, {algorithm: contact force})
        "a": ("350", {"ours": 50.0, "crouch": 60.0, "baseline": 20.0}),
        "b": ("350", {"ours": 70.0, "crouch": 60.0, "baseline": 90.0}),
        "c": ("750", {"ours": 80.0, "crouch": 90.0, "baseline": 100.0}),
        "d": ("750", {"ours": 60.0, "crouch": 60.0, "baseline": 100.0}),  # a tie is not a win
    }
    rows = [{"scenario": "stance-push", "config": c, "force": level, "algorithm": a, "contact_force": str(v)}
            for c, (level, algs) in values.items() for a, v in algs.items()]
    got = targets.level_ratios(rows, "stance-push", "force", "contact_force")
    assert got["350"] == (60.0 / 55.0, "baseline", 0.0)  # ours 60 against Baseline's 55; wins neither config
    assert got["750"] == (70.0 / 75.0, "crouch", 0.5)  # wins c, ties d
    no_walker = targets.level_ratios(rows, "stance-push", "force", "contact_force", skip=("baseline",))
    assert no_walker["350"] == (1.0, "crouch", 0.5)  # against the crouch alone ours wins a


def test_targets_name_the_configs_where_ours_drops_a_robot_the_walker_keeps_up():
    """The walk-break falls table lists the configs in which Baseline (the walker left in control) never falls and ours
    falls at least once; a config where both fall, or where ours stands, is not one."""
    targets = _results_script("targets")
    rates = {"a_0.4mps": (0.0, 0.25), "b_0.4mps": (0.0, 0.0), "c_0.4mps": (0.5, 1.0), "d_0.4mps": (0.0, 1.0)}
    rows = [{"scenario": "walk-break", "config": c, "algorithm": a, "fall_rate": str(v)}
            for c, (base, ours) in rates.items() for a, v in (("baseline", base), ("ours", ours))]
    rows.append({"scenario": "stance-push", "config": "350N", "algorithm": "ours", "fall_rate": "1"})
    assert targets.walker_stands_ours_falls(rows) == ["a_0.4mps", "d_0.4mps"]


def test_targets_count_ties_apart_from_wins():
    """The share of configs ours wins counts strict wins; the bracketed one, configs no algorithm beats, adds ties."""
    targets = _results_script("targets")
    values = {"a": {"ours": 40.0, "baseline": 40.0, "dpc": 60.0}, "b": {"ours": 50.0, "baseline": 70.0, "dpc": 60.0},
              "c": {"ours": 80.0, "baseline": 70.0, "dpc": 60.0}, "d": {"ours": 30.0, "baseline": 30.0, "dpc": 30.0}}
    rows = [{"scenario": "walk-break", "config": c, "algorithm": a, "contact_force": str(v)}
            for c, algs in values.items() for a, v in algs.items()]
    not_beaten, lowest = targets.config_shares(rows, "walk-break", "contact_force")
    assert lowest == 0.25  # b
    assert not_beaten == 0.75  # a, b, d


def _evaluate(out: Path, *extra: str) -> None:
    """Walk-break at 0.15 m/s after two left-leg failures (where DPC's stiff hold has an actuation impulse, the
    ratio's denominator), one rollout at seed 15: what targets.py reads."""
    from g1fall_cli.main import app
    from typer.testing import CliRunner

    result = CliRunner().invoke(app, ["evaluate", "--scenario", "walk-break", "--speeds", "0.15", "--broken",
                                      "left_knee,left_ankle_pitch", "-a", "baseline", "-a", "ztc", "-a", "dpc", "-a",
                                      "ours", "--rollouts", "1", "--seed", "15", "--workers", "1", "--out", str(out),
                                      *extra])
    assert result.exit_code == 0, result.output


def test_targets_leave_out_longer_window_runs_of_another_policy(tmp_path):
    """targets.py reads a folder's walk-break runs recorded for 6 s only when they evaluated the same ``ours`` file as
    the folder's tables: after a new policy is shipped, the old one's runs are named and left out, not mixed in. The
    folder is laid out as the held-out seeds' (``summary_seed<N>.json`` and a ``walk-break_6s_seed<N>/`` run)."""
    import json

    targets = _results_script("targets")
    _evaluate(tmp_path / "seed15")
    for name in ("summary", "configs", "run"):
        suffix = ".csv" if name == "configs" else ".json"
        (tmp_path / "seed15" / f"{name}{suffix}").rename(tmp_path / f"{name}_seed15{suffix}")
    _evaluate(tmp_path / "walk-break_6s_seed15", "--window", "6")
    assert "The same rollouts recorded for 6 s" in targets.table(tmp_path)
    run_file = tmp_path / "walk-break_6s_seed15" / "run.json"
    run = json.loads(run_file.read_text())
    run["algorithms"]["ours"]["policy_sha256"] = "0" * 64  # recorded for another policy file
    run_file.write_text(json.dumps(run))
    text = targets.table(tmp_path)
    assert "The same rollouts recorded for 6 s" not in text
    assert "1 longer-window run(s) in" in text and "evaluated another policy file" in text
