"""The hold action (``env.leg_gain_max``): a 30th action that sets the leg joints' PD gains, from the mapping
to the env, the benchmark controller and the config. Training, widening a 29-action run and export: test_train.py."""

import numpy as np
import pytest

from g1fall.bench import benchmark
from g1fall.bench.benchmark import AlgorithmSpec
from g1fall.bench.controllers import DPC, LearnedPolicy
from g1fall.bench.scenarios import Grid, configs
from g1fall.contract import LEGS, SCRIPTED_CROUCH, Actuation, Gains
from g1fall.learn import config as config_mod
from g1fall.learn.curriculum import CurriculumConfig
from g1fall.learn.env import EnvConfig, G1FallEnv
from g1fall.sim.robot import DEFAULT_POSE, NJ

STIFF = Actuation(action_scale=1.0, pd_gain_scale=1.0, leg_gain_scale=0.1, crouch=1.2, leg_gain_max=1.0)


def test_leg_scale_is_the_soft_gain_at_s_up_to_0_and_rises_geometrically_to_leg_gain_max():
    assert STIFF.has_hold and STIFF.n_actions == 30 and SCRIPTED_CROUCH.n_actions == 29
    for s in (-1.0, -0.3, 0.0, float("nan")):
        assert STIFF.leg_scale(s) == 0.1
    assert STIFF.leg_scale(1.0) == pytest.approx(1.0) and STIFF.leg_scale(5.0) == pytest.approx(1.0)
    assert STIFF.leg_scale(0.5) == pytest.approx(np.sqrt(0.1))
    assert SCRIPTED_CROUCH.leg_scale(1.0) == 0.1  # no hold action: always the soft legs
    # a = 0 is the scripted crouch: the same gains and target, and no extra a = 0 prior in the tables
    assert STIFF.without_hold() == SCRIPTED_CROUCH
    np.testing.assert_array_equal(STIFF.gains()[0], SCRIPTED_CROUCH.gains()[0])
    with pytest.raises(ValueError, match="bad leg_gain_max 0.05; accepted: 0 .* >= leg_gain_scale"):
        Actuation(leg_gain_scale=0.1, leg_gain_max=0.05)


def test_command_blends_the_soft_target_into_the_default_pose():
    a = np.append(np.full(29, 0.5), 0.25)
    soft = SCRIPTED_CROUCH.command(a[:29])
    np.testing.assert_allclose(STIFF.command(a), 0.75 * soft + 0.25 * DEFAULT_POSE)
    np.testing.assert_array_equal(STIFF.command(np.append(a[:29], 1.0)), DEFAULT_POSE)
    np.testing.assert_array_equal(STIFF.command(np.append(a[:29], -0.5)), soft)


def test_gains_at_s_1_are_dpcs_on_the_legs_and_fresh_arrays_leave_the_old_ones_alone():
    g = Gains(STIFF)
    kp_soft, kd_soft = g.kp.copy(), g.kd.copy()
    assert not g.update(-0.5)  # still the soft gains: nothing to rewrite
    old = g.kp
    assert g.update(1.0, fresh=True) and g.kp is not old
    np.testing.assert_array_equal(old, kp_soft)  # handed on (World's latency queue): unchanged
    kp_dpc, kd_dpc = DPC().kp, DPC().kd
    np.testing.assert_array_equal(g.kp[LEGS], kp_dpc[LEGS])  # exactly DPC's numbers
    np.testing.assert_array_equal(g.kd[LEGS], kd_dpc[LEGS])
    np.testing.assert_array_equal(g.kp[~LEGS], kp_soft[~LEGS])  # arms and waist as in the soft mapping
    np.testing.assert_array_equal(g.kd[~LEGS], kd_soft[~LEGS])
    same = g.kp
    assert g.update(0.0) and g.kp is same  # in place by default (the training env rewrites the model itself)
    np.testing.assert_array_equal(g.kp, kp_soft)


def _envs():
    cur = CurriculumConfig(walk_start_prob=0.0, break_prob=0.5)
    return [G1FallEnv(EnvConfig(actuation=a, walker_bank_seconds=1.0, curriculum=cur), seed=0)
            for a in (SCRIPTED_CROUCH, STIFF)]


def test_env_with_s_at_or_below_0_is_the_29_action_env_step_for_step():
    soft, stiff = _envs()
    assert soft.action_space.shape == (29,) and stiff.action_space.shape == (30,)
    rng = np.random.default_rng(0)
    for episode in range(2):
        o1, _ = soft.reset(seed=10 + episode)
        o2, _ = stiff.reset(seed=10 + episode)
        for t in range(60):
            a = rng.uniform(-1, 1, 29)
            r = [soft.step(a), stiff.step(np.append(a, -0.4 if episode else 0.0))]
            for key in ("obs", "history", "privileged"):
                np.testing.assert_array_equal(r[0][0][key], r[1][0][key])
            if episode == 0 or t > 0:  # action_rate counts s too: its first step from a_{-1} = 0 to -0.4
                assert r[0][1] == r[1][1]


def test_env_writes_the_stiff_leg_gains_into_the_model_at_the_latency_step():
    _, env = _envs()
    env.reset(seed=4)
    m = env.world.model
    env.step(np.append(np.zeros(29), 1.0))
    np.testing.assert_array_equal(env._target, DEFAULT_POSE)  # s = 1: DPC's target, whatever a[:29]
    expected = DPC().kp * env.gain_scale
    np.testing.assert_allclose(m.actuator_gainprm[LEGS, 0], expected[LEGS] * env.world.alive[LEGS])
    np.testing.assert_allclose(m.actuator_gainprm[~LEGS, 0], (SCRIPTED_CROUCH.gains()[0] * env.gain_scale)[~LEGS])
    env.step(np.append(np.zeros(29), -1.0))
    np.testing.assert_allclose(m.actuator_gainprm[:, 0], SCRIPTED_CROUCH.gains()[0] * env.gain_scale * env.world.alive)


def test_s_1_is_dpcs_hold_rollout_for_rollout_and_keeps_up_a_robot_that_the_soft_legs_drop(world):
    """At s = 1 the command is DPC's (default pose, its gains) whatever a[:29]: the same rollouts, bit for bit; in
    a walk-break config where DPC's hold stands (left hip yaw at 0.15 m/s) it stands, where s = 0 falls."""
    rng = np.random.default_rng(0)

    def policy(s):
        return LearnedPolicy(lambda history: np.append(rng.uniform(-1, 1, 29), s).astype(np.float32), STIFF)

    cfg = next(c for c in configs("walk-break", Grid(speeds=(0.15,))) if c.broken == "left_hip_yaw")
    specs = [AlgorithmSpec("dpc"), AlgorithmSpec("ours", policy(1.0)), AlgorithmSpec("soft", policy(0.0), kind="learned")]
    res = benchmark.run_config(cfg, specs, 2, seed=3, world=world)
    for m in ("contact_force", "motion_energy", "actuation_impulse", "fell"):
        np.testing.assert_array_equal(res["dpc"][m], res["ours"][m])
    assert not res["ours"]["fell"].any() and res["soft"]["fell"].all()
    target, kp, kd = policy(0.5).act(world)  # halfway: between the two targets, legs at sqrt(0.1 * 1) of DPC's
    assert kp[3] == pytest.approx(np.sqrt(0.1) * DPC().kp[3])


def test_the_benchmark_runs_a_hold_policy_and_adds_no_extra_prior(world):
    """Its a = 0 controller is the scripted crouch (already in every table), and a policy that keeps s ≤ 0 gives
    the crouch's rollouts exactly."""
    soft = LearnedPolicy(lambda history: np.zeros(30, dtype=np.float32), STIFF)
    specs = [AlgorithmSpec("crouch"), AlgorithmSpec("ours", soft)]
    assert [s.label for s in benchmark.with_priors(specs)] == ["crouch", "ours"]
    cfg = configs("walk-break", Grid(speeds=(0.15,)))[0]
    res = benchmark.run_config(cfg, specs, 1, seed=3, world=world)
    for m in ("contact_force", "motion_energy", "actuation_impulse"):
        np.testing.assert_array_equal(res["crouch"][m], res["ours"][m])


def test_leg_gain_max_below_the_soft_gain_is_a_one_line_config_error():
    parsed = config_mod.parse({"env": {"leg_gain_scale": 0.1, "leg_gain_max": 1.0}}).env.actuation
    assert parsed.leg_gain_max == 1.0 and parsed.n_actions == 30
    assert config_mod.parse({}).env.actuation.n_actions == NJ  # off by default
    with pytest.raises(config_mod.ConfigError, match=r"bad G1Fall-v0.env.leg_gain_max 0.05; accepted: 0 \(no "
                                                     r"hold action\) or a number >= env.leg_gain_scale \(0.1\)"):
        config_mod.parse({"env": {"leg_gain_scale": 0.1, "leg_gain_max": 0.05}})
    with pytest.raises(config_mod.ConfigError, match="bad G1Fall-v0.env.leg_gain_max -1"):
        config_mod.parse({"env": {"leg_gain_max": -1}})
