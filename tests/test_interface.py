"""The README's robot-side interface table equals what the code does."""

import re
from pathlib import Path

import numpy as np

from g1fall.contract import HISTORY, N_OBS, actor_obs, fall_pd_gains
from g1fall.sim.robot import DEFAULT_POSE, JOINT_NAMES, NJ, World

ROOT = Path(__file__).resolve().parent.parent
README = (ROOT / "README.md").read_text()
SECTION = README[README.index("### Robot-side interface") :]


def _results_script(name: str):
    """A script of ``results/`` (not a package) loaded as a module."""
    import importlib.util

    spec = importlib.util.spec_from_file_location(name, ROOT / "results" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_joint_table_matches_the_code():
    rows = re.findall(r"^\| (\d+) \| (\w+) \| (-?[\d.]+) \| ([\d.]+) \| ([\d.]+) \| ([\d.]+) \|$", SECTION, re.M)
    assert [r[1] for r in rows] == list(JOINT_NAMES)
    kp, kd = fall_pd_gains()
    effort = World().effort_limit
    for i, (idx, _, q0, p, d, e) in enumerate(rows):
        assert int(idx) == i
        assert abs(float(q0) - DEFAULT_POSE[i]) < 5e-4
        assert abs(float(p) - kp[i]) < 0.05 and abs(float(d) - kd[i]) < 0.005
        assert float(e) == effort[i]


def test_observation_layout_matches_actor_obs():
    assert f"[1, {HISTORY}, {N_OBS}]" in SECTION and f"[1, {NJ}]" in SECTION
    rows = dict(re.findall(r"^\| (\d+(?:–\d+)?) \| ([^|]+) \|", SECTION, re.M))
    w = World()
    w.reset()
    w.data.qvel[6:] = np.arange(NJ) * 0.01
    w.q[:] = DEFAULT_POSE + 0.1
    last = np.linspace(-1, 1, NJ)
    obs = actor_obs(w, last)
    spans = {k: tuple(int(x) for x in k.split("–")) if "–" in k else (int(k), int(k)) for k in rows}
    q_span = next(s for k, s in spans.items() if "q − q₀" in rows[k])
    qd_span = next(s for k, s in spans.items() if "q̇" in rows[k] and "q − q₀" not in rows[k])
    a_span = next(s for k, s in spans.items() if "previous action" in rows[k])
    np.testing.assert_allclose(obs[q_span[0] : q_span[1] + 1], 0.1, atol=1e-6)
    np.testing.assert_allclose(obs[qd_span[0] : qd_span[1] + 1], np.arange(NJ) * 0.01, atol=1e-6)
    np.testing.assert_allclose(obs[a_span[0] : a_span[1] + 1], last, atol=1e-6)
    assert a_span[1] + 1 == N_OBS


def test_readme_results_table_is_the_committed_evaluation():
    """The README's shipped-policy table is ``summary_markdown`` of ``results/shipped/summary.json``: the
    output of the command printed above it."""
    import json

    from g1fall.bench.report import paired_markdown, summary_markdown

    summary = json.loads((Path(__file__).resolve().parent.parent / "results/shipped/summary.json").read_text())
    assert summary_markdown(summary) in README
    assert set(summary) == {"stance-push", "walk-push", "walk-break"}
    assert all(set(algs) == {"baseline", "ztc", "dpc", "crouch", "ours", "ours-a0"} for algs in summary.values())
    assert paired_markdown(summary) in README  # and its paired differences


def test_readme_sentences_about_the_shipped_policy_are_generated():
    """The first-screen sentence and the "where ours still loses" list are what ``results/update_readme.py``
    writes from ``results/shipped/summary.json``: no number about the shipped policy there is typed by hand."""
    import json

    update_readme = _results_script("update_readme")
    summary = json.loads((ROOT / "results/shipped/summary.json").read_text())
    assert update_readme.headline(summary) in README
    assert update_readme.findings(summary) in README
    assert update_readme.deployed_section() in README  # the oracle-against-detector table
    assert update_readme.tune_section() in README  # the tuning study's state and confirmation, from its study.db


def test_committed_targets_file_is_what_targets_py_writes():
    """results/shipped/targets.md (issue #13's targets at three seeds, the deployed system) is the output of
    ``python results/targets.py`` on the committed files beside it."""
    targets = _results_script("targets")
    text = targets.table()
    assert text == (ROOT / "results/shipped/targets.md").read_text()
    assert "seed 0, seed 1, seed 2" in text and "The deployed system, ours@det" in text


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


def test_targets_leave_out_longer_window_runs_of_another_policy(tmp_path):
    """targets.py reads a folder's walk-break runs recorded for 6 s only when they evaluated the same ``ours`` file as
    the folder's tables: after a new policy is shipped, the old one's runs are named and left out, not mixed in."""
    import json
    import shutil

    targets = _results_script("targets")
    held = ROOT / "results" / "heldout"
    for name in ("summary_seed15.json", "configs_seed15.csv", "run_seed15.json"):
        shutil.copy(held / name, tmp_path / name)
    shutil.copytree(held / "walk-break_6s_seed15", tmp_path / "walk-break_6s_seed15")
    assert "The same rollouts recorded for 6 s" in targets.table(tmp_path)
    run_file = tmp_path / "walk-break_6s_seed15" / "run.json"
    run = json.loads(run_file.read_text())
    run["algorithms"]["ours"]["policy_sha256"] = "0" * 64  # recorded for another policy file
    run_file.write_text(json.dumps(run))
    text = targets.table(tmp_path)
    assert "The same rollouts recorded for 6 s" not in text
    assert "1 longer-window run(s) in" in text and "evaluated another policy file" in text
