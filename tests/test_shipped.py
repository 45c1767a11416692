"""The fall policy shipped with g1fall: it loads by default and beats DPC on contact force and motion energy."""

import os
import shutil

import numpy as np

from g1fall.bench import controllers
from g1fall.bench.benchmark import AlgorithmSpec, make_controller, run_config
from g1fall.bench.controllers import LearnedPolicy, Walker
from g1fall.bench.detector import load_gate
from g1fall.bench.scenarios import WALKER, Config, Grid, configs, find_config
from g1fall.contract import ONNX_INPUT, onnx_session
from g1fall.sim.assets import shipped_policy


def test_shipped_policy_is_the_default_for_ours():
    path = shipped_policy()
    assert path.is_file() and path.stat().st_size < 2_000_000
    policy = make_controller(AlgorithmSpec("ours"), Walker(WALKER))
    assert isinstance(policy, LearnedPolicy)


def _mean_metrics(world, cfgs, seed: int = 123) -> dict[str, dict[str, float]]:
    """{algorithm: {metric: mean over configs}} for DPC, the crouch and ours, one rollout per config."""
    specs = [AlgorithmSpec("dpc"), AlgorithmSpec("crouch"), AlgorithmSpec("ours")]
    values: dict[str, dict[str, list]] = {a.name: {"contact_force": [], "motion_energy": []} for a in specs}
    for cfg in cfgs:
        res = run_config(cfg, specs, n_rollouts=1, seed=seed, world=world)
        for name, metrics in values.items():
            for metric, acc in metrics.items():
                acc.append(res[name][metric].mean())
    return {name: {m: float(np.mean(v)) for m, v in metrics.items()} for name, metrics in values.items()}


def test_shipped_policy_beats_dpc_on_contact_force_and_motion_energy(world):
    """A third of the stance-push grid (24 configs: every force and direction, the pushed body rotating through
    head, pelvis and torso), one rollout each, the default push, a seed the README table does not use: ours below
    DPC and below its own untrained prior, the crouch, on contact force and motion energy. Measured for the
    shipped policy (run 9's 15.6M) at seeds 123 / 7: contact force 0.871 / 0.864 × DPC's and 0.881 / 0.877 × the
    crouch's, motion energy 0.741 / 0.732 × DPC's and 0.886 / 0.876 × the crouch's. (Until session 13 this took
    every third config, which is the head pushes only: there ours ties the crouch on contact force, 1.03 / 1.04 ×,
    as the per-factor table of results/shipped/targets.md says.)"""
    grid = configs("stance-push")
    cfgs = [c for i, c in enumerate(grid) if i % 3 == (i // 3) % 3]  # the body is the grid's innermost factor
    assert len(cfgs) == 24 and {c.body for c in cfgs} == {"head", "pelvis", "torso"}
    m = _mean_metrics(world, cfgs)
    assert m["ours"]["contact_force"] < 0.92 * m["dpc"]["contact_force"], m
    assert m["ours"]["motion_energy"] < 0.85 * m["dpc"]["motion_energy"], m
    assert m["ours"]["contact_force"] < 0.95 * m["crouch"]["contact_force"], m
    assert m["ours"]["motion_energy"] < 0.95 * m["crouch"]["motion_energy"], m


def test_shipped_policy_falls_softly_after_a_walking_failure(world):
    """The six left-leg failures at 0.4 m/s: ours falls with about half of DPC's motion energy (measured 0.49 at
    seed 123 with run 9's network; 0.24, and 0.62 × DPC's contact force, with the fault network shipped since
    session 27) and no more contact force. Baseline's lower energy at this speed is the walker
    staying up in half of them; over all three speeds ours is lower (README table)."""
    m = _mean_metrics(world, configs("walk-break", Grid(speeds=(0.4,))))
    assert m["ours"]["motion_energy"] < 0.6 * m["dpc"]["motion_energy"], m
    assert m["ours"]["contact_force"] < m["dpc"]["contact_force"], m


def test_shipped_policy_stands_where_dpc_stands_after_a_slow_failure(world):
    """The shipped file carries the fault hold gate of hyperparams/hold_gate.yml: after a left hip yaw failure at
    0.15 m/s (seed 3) DPC's stiff hold keeps both rollouts up, and so does ours (its network alone at the failure
    drops both: tests/test_hold_gate.py)."""
    policy = LearnedPolicy.from_onnx(shipped_policy())
    assert (policy.hold_gate, policy.release_rule) == load_gate()
    res = run_config(find_config("walk-break", "left_hip_yaw_0.15mps"), [AlgorithmSpec("dpc"), AlgorithmSpec("ours")],
                     n_rollouts=2, seed=3, world=world)
    assert not res["dpc"]["fell"].any() and not res["ours"]["fell"].any()
    assert np.isnan(res["ours"]["trigger_time"]).all()  # held for the whole window: the rule never let go


def test_shipped_policy_walks_on_where_the_walker_walks_on_after_an_ankle_failure(world):
    """The gate's walker route: after a right ankle-roll failure at 0.75 m/s (seed 3, not in the README's grid) the
    walker walks on in both rollouts, DPC's stiff hold falls in both, and ours is the walker's rollout: up, the
    detector never fired."""
    res = run_config(Config("walk-break", speed=0.75, broken="right_ankle_roll"),
                     [AlgorithmSpec("baseline"), AlgorithmSpec("dpc"), AlgorithmSpec("ours")], n_rollouts=2, seed=3,
                     world=world)
    assert res["dpc"]["fell"].all() and not res["baseline"]["fell"].any() and not res["ours"]["fell"].any()
    np.testing.assert_array_equal(res["ours"]["contact_force"], res["baseline"]["contact_force"])
    assert np.isnan(res["ours"]["trigger_time"]).all()


def test_a_policy_file_is_opened_once_per_process_and_again_once_rewritten(tmp_path):
    """run_config builds its controllers per config: the ONNX session is cached per file (and its mtime/size),
    and two policies on the one cached session act as a fresh session does."""
    path = tmp_path / "policy.onnx"
    shutil.copy(shipped_policy(), path)
    before = controllers._policy_session.cache_info()
    first, second = LearnedPolicy.from_onnx(path), LearnedPolicy.from_onnx(path)
    after = controllers._policy_session.cache_info()
    assert (after.misses - before.misses, after.hits - before.hits) == (1, 1)
    fresh = onnx_session(path)
    rng = np.random.default_rng(0)
    for policy in (first, second, first):
        history = rng.normal(size=(1, 10, 92)).astype(np.float32)
        np.testing.assert_array_equal(policy._run(history), fresh.run(None, {ONNX_INPUT: history})[0][0])
    stat = path.stat()
    os.utime(path, ns=(stat.st_atime_ns, stat.st_mtime_ns + 1_000_000_000))  # the file is rewritten in place
    LearnedPolicy.from_onnx(path)
    assert controllers._policy_session.cache_info().misses - after.misses == 1
