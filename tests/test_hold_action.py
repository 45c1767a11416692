"""The hold action (``env.leg_gain_max``): a 30th action s that latches DPC's stiff hold from the takeover until the
first s ≤ 0, then the soft mapping for good; the mapping, the env, the benchmark controller and the config. Training,
widening a 29-action run and export: test_train.py."""

import numpy as np
import pytest

from g1fall.bench import benchmark
from g1fall.bench.benchmark import AlgorithmSpec
from g1fall.bench.controllers import DPC, LearnedPolicy
from g1fall.bench.detector import RELEASE_FILE, FallDetector, load_config
from g1fall.bench.scenarios import Grid, configs
from g1fall.contract import HOLD_TARGET, LEGS, SCRIPTED_CROUCH, Actuation, HoldActionLatch
from g1fall.learn import config as config_mod
from g1fall.learn.curriculum import CurriculumConfig
from g1fall.learn.env import EnvConfig, G1FallEnv
from g1fall.sim.robot import DEFAULT_POSE, NJ

HOLD = Actuation(action_scale=1.0, pd_gain_scale=1.0, leg_gain_scale=0.1, crouch=1.2, leg_gain_max=1.0)


def test_the_hold_is_dpc_and_a_release_is_for_good():
    assert HOLD.has_hold and HOLD.n_actions == 30 and SCRIPTED_CROUCH.n_actions == 29
    np.testing.assert_array_equal(HOLD_TARGET, DEFAULT_POSE)
    for mine, dpc in zip(HOLD.hold_gains(), (DPC().kp, DPC().kd)):
        np.testing.assert_array_equal(mine, dpc)  # exactly DPC's numbers
    # released, the soft mapping: the scripted crouch's, and no extra a = 0 controller in the tables
    assert HOLD.without_hold() == SCRIPTED_CROUCH
    np.testing.assert_array_equal(HOLD.gains()[0], SCRIPTED_CROUCH.gains()[0])
    latch = HoldActionLatch(HOLD)
    assert [latch.update(s) for s in (1.0, 0.3, 0.01, -0.2, 1.0, 1.0)] == [True] * 3 + [False] * 3
    latch.reset()
    assert latch.held and not latch.update(float("nan"))  # NaN releases (the soft mapping)
    never = HoldActionLatch(SCRIPTED_CROUCH)
    assert not never.held and not never.update(1.0)  # no hold action: released from the start
    with pytest.raises(ValueError, match="bad leg_gain_max 0.05; accepted: 0 .* >= leg_gain_scale"):
        Actuation(leg_gain_scale=0.1, leg_gain_max=0.05)


def _envs(walk_start_prob: float = 0.0):
    # no actuator latency: a command acts from the tick's first physics step (with latency the hold, which starts at
    # the takeover, would act until then and the two envs would part)
    cur = CurriculumConfig(walk_start_prob=walk_start_prob, break_prob=0.5, latency_steps=(0, 0))
    return [G1FallEnv(EnvConfig(actuation=a, walker_bank_seconds=1.0, curriculum=cur), seed=0)
            for a in (SCRIPTED_CROUCH, HOLD)]


def test_env_released_at_the_first_step_is_the_29_action_env_step_for_step():
    """Walking starts: the event comes at the first step, where s ≤ 0 releases the hold at once."""
    soft, hold = _envs(walk_start_prob=1.0)
    assert soft.action_space.shape == (29,) and hold.action_space.shape == (30,)
    rng = np.random.default_rng(0)
    for episode in range(2):
        soft.reset(seed=10 + episode)
        hold.reset(seed=10 + episode)
        for t in range(60):
            a = rng.uniform(-1, 1, 29)
            s = -0.4 if t == 0 else rng.uniform(-1, 1)  # after the release s does nothing
            r = [soft.step(a), hold.step(np.append(a, s))]
            for key in ("obs", "history", "privileged"):
                np.testing.assert_array_equal(r[0][0][key], r[1][0][key])
            assert r[0][1] == r[1][1]


def test_env_holds_dpcs_command_until_the_release_then_the_soft_mapping():
    _, env = _envs()
    env.reset(seed=4)
    assert env.event_tick > 1  # a standing start: before the event s cannot release the hold
    for _ in range(env.event_tick):
        env.step(np.append(np.zeros(29), -1.0))
        assert env.latch.held
        np.testing.assert_array_equal(env._command[0], DEFAULT_POSE)
    m = env.world.model
    a = np.random.default_rng(1).uniform(-1, 1, 29)
    for _ in range(3):
        obs = env.step(np.append(a, 0.7))[0]
        np.testing.assert_array_equal(env._command[0], DEFAULT_POSE)  # held: DPC's target, whatever a[:29]
        np.testing.assert_allclose(m.actuator_gainprm[:, 0], DPC().kp * env.gain_scale * env.world.alive)
        assert not obs["obs"][63:].any()  # the observation's a_{t-1} stays 0 while held
    env.step(np.append(a, -0.1))
    np.testing.assert_allclose(env._command[0], SCRIPTED_CROUCH.command(a))
    np.testing.assert_allclose(m.actuator_gainprm[:, 0], SCRIPTED_CROUCH.gains()[0] * env.gain_scale * env.world.alive)
    obs = env.step(np.append(a, 1.0))[0]  # s back above 0: still released
    np.testing.assert_allclose(env._command[0], SCRIPTED_CROUCH.command(a))
    np.testing.assert_allclose(obs["obs"][63:], np.clip(a, -1, 1).astype(np.float32))


def test_held_throughout_is_dpc_rollout_for_rollout_and_keeps_up_a_robot_that_the_soft_mapping_drops(world):
    """In a walk-break config where DPC's hold stands (left hip yaw at 0.15 m/s) a policy that never releases has
    DPC's rollouts bit for bit and stands; one that releases at once (the soft mapping) falls."""
    rng = np.random.default_rng(0)

    def policy(s):
        return LearnedPolicy(lambda history: np.append(rng.uniform(-1, 1, 29), s).astype(np.float32), HOLD)

    cfg = next(c for c in configs("walk-break", Grid(speeds=(0.15,))) if c.broken == "left_hip_yaw")
    specs = [AlgorithmSpec("dpc"), AlgorithmSpec("ours", policy(0.5)), AlgorithmSpec("soft", policy(0.0), kind="learned")]
    res = benchmark.run_config(cfg, specs, 2, seed=3, world=world)
    for m in ("contact_force", "motion_energy", "actuation_impulse", "fell"):
        np.testing.assert_array_equal(res["dpc"][m], res["ours"][m])
    assert not res["ours"]["fell"].any() and res["soft"]["fell"].all()


def test_the_controller_latches_like_the_env_and_restarts_held_at_each_takeover(world):
    s_seq = iter([1.0, -1.0, 1.0, 1.0])
    ctrl = LearnedPolicy(lambda history: np.append(np.full(29, 0.5), next(s_seq)).astype(np.float32), HOLD)
    world.reset(joint_pos=DEFAULT_POSE)
    ctrl.reset(world)
    target, kp, _ = ctrl.act(world)
    np.testing.assert_array_equal(target, DEFAULT_POSE) and np.testing.assert_array_equal(kp, DPC().kp)
    assert not ctrl.last_action.any()
    for _ in range(2):  # released at the second tick, and s = 1 after it changes nothing
        target, kp, _ = ctrl.act(world)
        np.testing.assert_allclose(target, SCRIPTED_CROUCH.command(np.full(29, 0.5)))
        np.testing.assert_array_equal(kp, SCRIPTED_CROUCH.gains()[0])
    ctrl.reset(world)  # the next takeover starts held again
    np.testing.assert_array_equal(ctrl.act(world)[0], DEFAULT_POSE)


def test_the_benchmark_runs_a_hold_policy_and_adds_no_extra_a0_controller(world):
    """Its a = 0 controller releases at once into the scripted crouch (already in every table), and a policy that
    outputs 0 gives the crouch's rollouts exactly."""
    soft = LearnedPolicy(lambda history: np.zeros(30, dtype=np.float32), HOLD)
    specs = [AlgorithmSpec("crouch"), AlgorithmSpec("ours", soft)]
    assert [s.label for s in benchmark.with_a0_controllers(specs)] == ["crouch", "ours"]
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
    assert LEGS.sum() == 12


WINDOWED = Actuation(action_scale=1.0, pd_gain_scale=1.0, leg_gain_scale=0.1, crouch=1.2, leg_gain_max=1.0,
                     hold_window=3.0)


def test_with_a_hold_window_s_counts_only_in_it_and_the_release_rule_lets_go_after():
    latch = HoldActionLatch(WINDOWED)
    assert WINDOWED.releases_by_rule and not HOLD.releases_by_rule and WINDOWED.without_hold() == SCRIPTED_CROUCH
    # in the window s decides and the rule does not; after it s does nothing and the rule's verdict does
    assert [latch.update(s, fired) for s, fired in ((1.0, True), (0.5, True), (1.0, False), (-1.0, False),
                                                     (-1.0, False), (1.0, True), (1.0, False))] == [True] * 5 + [False] * 2
    latch.reset()
    assert latch.update(1.0) and not latch.update(-0.1)  # s <= 0 inside the window releases, as without one
    for bad in (1.5, -1.0, float("nan")):
        with pytest.raises(ValueError, match=f"bad hold_window {bad!r}; accepted: a whole number of ticks >= 0"):
            Actuation(leg_gain_scale=0.1, leg_gain_max=1.0, hold_window=bad)
    with pytest.raises(ValueError, match="bad hold_window 3.0; .* 0 without the hold action"):
        Actuation(hold_window=3.0)
    with pytest.raises(config_mod.ConfigError, match=r"bad G1Fall-v0.env.hold_window 3; accepted: 0 without the "
                                                     r"hold action \(env.leg_gain_max 0\)"):
        config_mod.parse({"env": {"hold_window": 3}})
    parsed = config_mod.parse({"env": {"leg_gain_scale": 0.1, "leg_gain_max": 1.0, "hold_window": 3}})
    assert parsed.env.actuation.hold_window == 3 and parsed.env.actuation.releases_by_rule


@pytest.mark.parametrize("scenario", ["walk-break", "stance-push"])
def test_held_through_the_window_is_the_crouch_behind_dpcs_hold_released_by_the_rule(world, scenario):
    """A policy that holds through its window and commands a = 0 after is ``crouch@hold`` (``--trigger hold``: DPC's
    hold until the release rule fires, then the crouch) rollout for rollout: where DPC stands it stands (left hip
    yaw at 0.15 m/s), under a 750 N push the rule lets go and it falls."""
    ctrl = LearnedPolicy(lambda history: np.append(np.zeros(29), 1.0).astype(np.float32), WINDOWED)
    if scenario == "walk-break":
        cfg = next(c for c in configs("walk-break", Grid(speeds=(0.15,))) if c.broken == "left_hip_yaw")
    else:
        cfg = configs("stance-push", Grid(forces=(750.0,), directions=(0.0,), bodies=("torso",)))[0]
    specs = [AlgorithmSpec("crouch", trigger="hold"), AlgorithmSpec("ours", ctrl)]
    res = benchmark.run_config(cfg, specs, 2, seed=3, world=world)
    for m in ("contact_force", "motion_energy", "actuation_impulse", "fell"):
        np.testing.assert_array_equal(res["crouch@hold"][m], res["ours"][m])
    assert res["ours"]["fell"].all() == (scenario == "stance-push") and res["ours"]["fell"].any() == res["ours"]["fell"].all()


def test_env_with_a_hold_window_releases_where_the_rule_fires_on_its_states():
    cur = CurriculumConfig(walk_start_prob=0.0, break_prob=0.0, latency_steps=(0, 0), push_force=(700.0, 850.0))
    env = G1FallEnv(EnvConfig(actuation=WINDOWED, walker_bank_seconds=1.0, curriculum=cur), seed=0)
    env.set_progress(1.0)
    env.reset(seed=5)
    rule = FallDetector(load_config(RELEASE_FILE))
    released = None
    for t in range(env.n_ticks):
        fired = rule.observe(env.world) if t >= env.event_tick else False
        env.step(np.append(np.zeros(29), -1.0 if t >= env.event_tick + 3 else 1.0))  # s after the window: ignored
        if not env.latch.held:
            released = t - env.event_tick
            break
        assert not fired or t < env.event_tick + 3  # held past the window only while the rule is silent
    assert fired is not None and 3 <= released <= 20  # the rule let go within 0.4 s of a strong push
    np.testing.assert_allclose(env._command[0], WINDOWED.command(np.zeros(29)))


def test_hold_live_marks_the_steps_whose_s_can_release_and_only_they_count_in_the_log_probability():
    """The env's ``hold_live`` is 1 from the event on, while held, inside the window; ROAPolicy's log-probability and
    entropy leave s out everywhere else (there the env ignores it), and a 29-action env has no such key."""
    import torch as th

    from g1fall.learn.policy import ROAPolicy

    cur = CurriculumConfig(walk_start_prob=0.0, break_prob=0.0, latency_steps=(0, 0))
    env = G1FallEnv(EnvConfig(actuation=WINDOWED, walker_bank_seconds=1.0, curriculum=cur), seed=0)
    obs, _ = env.reset(seed=4)
    assert "hold_live" not in _envs()[0].reset(seed=4)[0]
    live = [obs["hold_live"][0]]
    for _ in range(env.event_tick + 6):
        obs = env.step(np.append(np.zeros(29), 1.0))[0]  # never released by s
        live.append(obs["hold_live"][0])
    assert env.event_tick > 1 and live == [0.0] * env.event_tick + [1.0] * 3 + [0.0] * 4
    policy = ROAPolicy(env.observation_space, env.action_space, lambda _: 1e-4)
    batch = {k: th.as_tensor(np.stack([v, v])) for k, v in obs.items()}
    batch["hold_live"] = th.tensor([[0.0], [1.0]])
    actions = th.as_tensor(np.random.default_rng(0).uniform(-1, 1, (2, 30)), dtype=th.float32)
    _, log_prob, entropy = policy.evaluate_actions(batch, actions)
    full = policy.get_distribution(batch).distribution
    per, ent = full.log_prob(actions), full.entropy()
    th.testing.assert_close(log_prob, th.stack([per[0, :29].sum(), per[1].sum()]))
    th.testing.assert_close(entropy, th.stack([ent[0, :29].sum(), ent[1].sum()]))
    _, _, rollout_log_prob = policy(batch, deterministic=True)  # what collection stores: the same count
    a = policy.get_distribution(batch).get_actions(deterministic=True)
    th.testing.assert_close(rollout_log_prob, policy.evaluate_actions(batch, a)[1])
