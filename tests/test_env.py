"""G1Fall-v0: env checkers, observation layout, reward terms by hand, Table II at p = 0 and 1."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

from g1fall.bench.detector import RELEASE_FILE, load_config, load_gate, tilt_of
from g1fall.bench.metrics import motion_energy
from g1fall.contract import HISTORY, N_OBS, actor_obs
from g1fall.learn import config as config_mod
from g1fall.learn import rewards
from g1fall.learn.curriculum import (
    CurriculumCallback,
    CurriculumConfig,
    initial_dof,
    push_magnitude_range,
    root_velocity_range,
    sample_broken,
    sample_push,
)
from g1fall.learn.env import N_PRIV, EnvConfig, G1FallEnv, WalkerBank, privileged_names
from g1fall.sim.robot import BREAKABLE, DEFAULT_POSE, JOINT_NAMES


@pytest.fixture(scope="module")
def env():
    cfg = EnvConfig(walker_bank_seconds=1.0)
    return G1FallEnv(cfg, seed=0)


def test_env_checkers(env):
    gym_check_env(env, skip_render_check=True)
    sb3_check_env(env, warn=False)


def test_observation_layout(env):
    obs, _ = env.reset(seed=1)
    assert obs["obs"].shape == (N_OBS,) == (92,)
    assert obs["history"].shape == (HISTORY, N_OBS)
    assert obs["privileged"].shape == (N_PRIV,) == (len(privileged_names()),)
    for _ in range(3):
        obs, *_ = env.step(env.action_space.sample())
    np.testing.assert_array_equal(obs["history"][-1], obs["obs"])
    np.testing.assert_array_equal(obs["obs"][5 + 2 * 29 :], np.clip(env._action, -1, 1).astype(np.float32))


def test_event_shows_in_privileged_vector_only_after_it_starts(env):
    env.cfg.curriculum.break_prob = 0.0
    env.cfg.curriculum.walk_start_prob = 0.0
    obs, _ = env.reset(seed=3)
    names = privileged_names()
    assert obs["privileged"][names.index("push_active")] == 0.0
    for _ in range(env.event_tick + 1):
        obs, *_ = env.step(np.zeros(29, dtype=np.float32))
    _, body, force, direction, _ = env.event
    e = obs["privileged"]
    assert e[names.index(f"push_{body}")] == 1.0
    assert e[names.index("push_fx")] == pytest.approx(force * np.cos(direction) / 100.0, rel=1e-5)
    env.cfg.curriculum = CurriculumConfig(walk_start_prob=0.3)


def test_episode_has_fixed_length_and_no_termination(env):
    env.reset(seed=4)
    steps, done = 0, False
    while not done:
        _, r, terminated, truncated, info = env.step(env.action_space.sample())
        assert not terminated and np.isfinite(r)
        assert set(info["reward_terms"]) == set(rewards.PAPER_WEIGHTS)
        steps, done = steps + 1, truncated
    assert steps == int(round(env.cfg.episode_seconds / 0.02))


def test_unstable_simulation_ends_the_episode_and_is_counted(env):
    env.reset(seed=5)
    before = env.n_unstable
    env.world.data.qvel[:] = np.nan
    _, reward, terminated, truncated, info = env.step(np.zeros(29, dtype=np.float32))
    assert truncated and not terminated and info["unstable"] and reward == 0.0
    assert env.n_unstable == before + 1
    env.reset(seed=6)  # and the env is usable again
    assert np.isfinite(env.world.data.qpos).all()


def test_zero_weight_switches_a_term_off(env):
    env.set_reward_weights({**rewards.PAPER_WEIGHTS, "torques": 0.0})
    env.reset(seed=7)
    _, _, _, _, info = env.step(env.action_space.sample())
    assert "torques" not in info["reward_terms"]
    env.set_reward_weights(dict(rewards.PAPER_WEIGHTS))
    with pytest.raises(ValueError, match="unknown reward term 'torque'"):
        env.set_reward_weights({"torque": -1.0})


def _state(**kw):
    n = 29
    base = dict(root_lin_vel=np.zeros(3), contact_force=np.zeros(30), body_weight=np.ones(30), critical=np.array([0, 14]),
                q=np.zeros(n), qd=np.zeros(n), qd_prev=np.zeros(n), q_low=-np.ones(n), q_high=np.ones(n),
                torque=np.zeros(n), torque_limit=np.full(n, 10.0), action=np.zeros(n), action_prev=np.zeros(n))
    base.update(kw)
    return rewards.RewardState(**base)


def test_each_reward_term_by_hand():
    assert rewards.root_velocity(_state(root_lin_vel=np.array([1.0, 2.0, 2.0]))) == pytest.approx(9.0)
    cf = np.zeros(30)
    cf[0], cf[14], cf[5] = 30.0, 40.0, 1000.0  # pelvis, torso, a knee
    assert rewards.critical_contact(_state(contact_force=cf)) == pytest.approx(50.0 - 10.0)
    cf_small = np.zeros(30)
    cf_small[0] = 6.0
    assert rewards.critical_contact(_state(contact_force=cf_small)) == 0.0
    w = np.ones(30)
    w[5] = 0.1
    assert rewards.body_contact(_state(contact_force=cf, body_weight=w)) == pytest.approx(30**2 + 40**2 + 100**2)
    q = np.zeros(29)
    qd = np.zeros(29)
    q[0], qd[0] = 1.2, 2.0  # past the upper soft limit, moving up: counts
    q[1], qd[1] = -1.5, -3.0  # past the lower, moving down: counts
    q[2], qd[2] = 1.5, -4.0  # past the upper, moving back: no impulse
    s = _state(q=q, qd=qd)
    assert rewards.actuation_impulse(s) == pytest.approx(4.0 + 9.0)
    assert rewards.dof_pos_limits(s) == pytest.approx(0.2 + 0.5 + 0.5)
    tau = np.zeros(29)
    tau[0], tau[1] = 10.0, -9.0  # 100 % and 90 % of a 10 N·m limit
    s = _state(torque=tau)
    assert rewards.torque_limits(s) == pytest.approx(0.05)
    assert rewards.torques(s) == pytest.approx(181.0)
    a = np.zeros(29)
    a[:2] = (0.3, 0.4)
    assert rewards.action_rate(_state(action=a)) == pytest.approx(0.5)
    qd_now = np.zeros(29)
    qd_now[3] = 3.0
    assert rewards.dof_acc(_state(qd=qd_now, qd_prev=np.ones(29))) == pytest.approx(28 * 1.0 + 4.0)
    total, terms = rewards.compute(_state(root_lin_vel=np.array([1.0, 0, 0])), {"root_velocity": -2.0, "torques": 0.0}, 0.02)
    assert terms == {"root_velocity": pytest.approx(-0.04)} and total == pytest.approx(-0.04)


def test_curriculum_table_at_p0_and_p1():
    assert push_magnitude_range(0.0) == (50.0, 350.0) and push_magnitude_range(1.0) == (150.0, 850.0)
    assert root_velocity_range(0.0) == (-0.1, 0.1) and root_velocity_range(1.0) == (-0.35, 0.35)
    rng = np.random.default_rng(0)
    i = JOINT_NAMES.index
    for p, bounds in ((0.0, {"waist_yaw": 0.2, "left_shoulder_pitch": 0.4}), (1.0, {"waist_yaw": 1.2, "left_shoulder_pitch": 1.4})):
        qs = np.array([initial_dof(rng, p, DEFAULT_POSE) for _ in range(4000)])
        for joint, b in bounds.items():
            assert qs[:, i(joint)].min() >= -b and qs[:, i(joint)].max() <= b
            assert qs[:, i(joint)].max() > 0.95 * b  # the whole range is used
        roll = qs[:, i("left_shoulder_roll")]
        assert roll.min() >= 0.15 and roll.max() <= 1.3 * p + 0.15 + 1e-12
        assert (qs[:, i("right_shoulder_roll")] <= -0.15).all()
        elbow = qs[:, i("left_elbow")]
        assert elbow.min() >= -0.1 - 0.3 * p and elbow.max() <= 0.1 + 0.6 * p
        assert np.abs(qs[:, i("waist_pitch")]).max() <= 0.5
        knee = qs[:, i("left_knee")]
        assert knee.min() >= 0.8 * 0.669 - 1e-12 and knee.max() <= 1.2 * 0.669 + 1e-12
    bodies = {sample_push(rng, 0.5)[0] for _ in range(200)}
    assert bodies == {"head", "torso", "pelvis"}
    # curriculum.push_force moves the p = 1 end of the push range; p = 0 stays Table II's
    assert push_magnitude_range(0.0, (450.0, 850.0)) == (50.0, 350.0)
    assert push_magnitude_range(0.5, (450.0, 850.0)) == (250.0, 600.0)
    forces = np.array([sample_push(rng, 1.0, (450.0, 850.0))[1] for _ in range(500)])
    assert forces.min() >= 450.0 and forces.max() <= 850.0 and forces.min() < 470.0 and forces.max() > 830.0
    assert {sample_broken(rng) for _ in range(500)} == set(BREAKABLE)


def test_curriculum_callback_reaches_the_base_envs():
    from stable_baselines3.common.logger import configure

    venv = VecNormalize(DummyVecEnv([lambda: G1FallEnv(EnvConfig(walker_bank_seconds=1.0)) for _ in range(2)]),
                        norm_obs_keys=["obs", "history", "privileged"])

    class FakeModel:  # what the callback reads of a model
        logger = configure(None, [])

        def get_env(self):
            return venv

    cb = CurriculumCallback(total_timesteps=1000, cfg=CurriculumConfig(progress_fraction=0.5))
    cb.init_callback(FakeModel())
    cb.num_timesteps = 250
    cb._on_rollout_start()
    assert venv.get_attr("progress") == [0.5, 0.5]  # through VecNormalize and DummyVecEnv to the base envs
    cb.num_timesteps = 900
    cb._on_rollout_start()
    assert venv.get_attr("progress") == [1.0, 1.0]
    assert CurriculumCallback(1000, CurriculumConfig(enabled=False)).progress() == 1.0


def test_shared_memory_vec_env_equals_dummy_vec_env():
    from g1fall.learn.train import _make_env
    from g1fall.learn.vec_env import SharedMemoryVecEnv

    cfg = EnvConfig(walker_bank_seconds=1.0, episode_seconds=0.2)  # 10 steps: auto-reset is exercised
    fns = [_make_env(cfg, seed) for seed in (1, 2, 3, 4, 5)]
    shared, dummy = SharedMemoryVecEnv(fns, n_workers=2), DummyVecEnv(fns)
    try:
        assert shared.slices == [[0, 1], [2, 3], [4]]  # the main process steps slice 0
        for venv in (shared, dummy):
            venv.seed(5)
        o1, o2 = shared.reset(), dummy.reset()
        for k in o1:
            np.testing.assert_array_equal(o1[k], o2[k])
        actions = np.random.default_rng(0).uniform(-1, 1, (12, 5, 29)).astype(np.float32)
        resets = 0
        for a in actions:
            (o1, r1, d1, i1), (o2, r2, d2, i2) = shared.step(a), dummy.step(a)
            for k in o1:
                np.testing.assert_array_equal(o1[k], o2[k])
            np.testing.assert_array_equal(r1, r2)
            np.testing.assert_array_equal(d1, d2)
            for x, y, done in zip(i1, i2, d1):
                assert ("terminal_observation" in x) == done
                if done:  # what PPO bootstraps from, Monitor's statistics, the episode's reward terms
                    np.testing.assert_array_equal(x["terminal_observation"]["obs"], y["terminal_observation"]["obs"])
                    assert x["TimeLimit.truncated"] and x["episode"]["r"] == y["episode"]["r"]
                    assert x["episode_reward_terms"] == y["episode_reward_terms"] != {}
            resets += int(d1.sum())
        assert d1.dtype == bool and r1.dtype == np.float32 and resets == 5
        shared.env_method("set_progress", 0.7, indices=[2, 4])
        assert shared.get_attr("progress") == [0.0, 0.0, 0.7, 0.0, 0.7]
        assert shared.env_method("set_progress", 0.2) == [None] * 5  # every env, through the workers' pipes
        assert shared.get_attr("progress", indices=[4, 0]) == [0.2, 0.2]
        assert shared.env_is_wrapped(Monitor) == [True] * 5
        with pytest.raises(AttributeError):
            shared.get_attr("no_such_attribute", indices=[3])  # raised in the main process, worker still serves
        assert shared.get_attr("progress", indices=[3]) == [0.2]
    finally:
        shared.close()
    assert not any(p.is_alive() for p in shared.processes)


class _FailingEnv(gym.Wrapper):
    """Raises in step after ``n`` steps (a stand-in for a crashing simulation)."""

    def __init__(self, env: gym.Env, n: int):
        super().__init__(env)
        self.n = n

    def step(self, action):
        self.n -= 1
        if self.n < 0:
            raise RuntimeError("simulated crash in env.step")
        return self.env.step(action)


def _failing_env():
    return _FailingEnv(G1FallEnv(EnvConfig(walker_bank_seconds=1.0), seed=0), n=2)


def _healthy_env():
    return G1FallEnv(EnvConfig(walker_bank_seconds=1.0), seed=0)


def test_shared_memory_vec_env_fails_fast_when_a_worker_dies_or_raises():
    import os
    import signal
    import time

    from g1fall.learn.vec_env import SharedMemoryVecEnv, WorkerDied

    zeros = np.zeros((2, 29), dtype=np.float32)
    venv = SharedMemoryVecEnv([_healthy_env, _healthy_env], n_workers=1)
    try:
        venv.reset()
        venv.step(zeros)
        os.kill(venv.processes[0].pid, signal.SIGKILL)  # what the OOM killer or `kill -9` does
        t0 = time.perf_counter()
        with pytest.raises(WorkerDied, match="worker 0 .*died"):
            venv.step(zeros)
        assert time.perf_counter() - t0 < 5.0  # one line within seconds, not a hang
    finally:
        venv.close()
    venv = SharedMemoryVecEnv([_healthy_env, _failing_env], n_workers=1)
    try:
        venv.reset()
        venv.step(zeros)
        venv.step(zeros)
        with pytest.raises(WorkerDied, match="simulated crash in env.step"):
            venv.step(zeros)
    finally:
        venv.close()


@pytest.mark.parametrize("kind", ["subproc", "shared"])
def test_a_vec_env_interrupted_in_the_middle_of_a_step_closes_at_once(kind):
    """Ctrl-C / SIGTERM inside ``step_wait``, after some workers' replies were read: SB3's SubprocVecEnv.close
    would wait for those replies again and hang training's interrupt path (seen as a flaky SIGTERM test)."""
    import threading

    from stable_baselines3.common.vec_env import SubprocVecEnv

    from g1fall.learn.vec_env import SharedMemoryVecEnv, close_promptly

    fns = [_healthy_env, _healthy_env]
    venv = (SubprocVecEnv(fns, start_method="forkserver") if kind == "subproc"
            else SharedMemoryVecEnv(fns, n_workers=1))
    wrapped = VecNormalize(venv)
    wrapped.reset()
    wrapped.step_async(np.zeros((2, 29), dtype=np.float32))
    if kind == "subproc":
        venv.remotes[0].recv()  # step_wait got this far when the signal came
    closer = threading.Thread(target=close_promptly, args=(wrapped,), daemon=True)
    closer.start()
    closer.join(timeout=20)
    assert not closer.is_alive(), "close hung"
    assert venv.closed and not any(p.is_alive() for p in venv.processes)


def test_motion_energy_term_is_the_robots_kinetic_energy(env):
    energy = np.array([0.5 * 2.0 * 1.5**2, 0.0, 3.0])
    assert rewards.motion_energy(_state(body_energy=energy)) == pytest.approx(2.25 + 3.0)
    # in the env, with the term on: dt · weight · Σ ½ m v² of the world after the step
    env.set_reward_weights({"motion_energy": -2.0})
    env.reset(seed=8)
    _, reward, _, _, info = env.step(np.zeros(29, dtype=np.float32))
    w, d = env.world, env.world.data
    ke = motion_energy(w.body_mass, d.cvel[1:], d.xipos[1:], d.subtree_com[1]).sum()
    assert ke > 0 and reward == pytest.approx(0.02 * -2.0 * ke) == info["reward_terms"]["motion_energy"]
    env.set_reward_weights(dict(rewards.PAPER_WEIGHTS))


def test_peak_terms_by_hand():
    s = _state(body_energy=np.array([3.0, 1.0, 0.5]), energy_peak=np.array([2.0, 4.0, 0.0]))
    assert rewards.motion_energy_peak(s) == pytest.approx(1.0 + 0.0 + 0.5)
    s = _state(contact_force=np.array([30.0, 5.0, 0.0]), contact_peak=np.array([10.0, 8.0, 0.0]))
    assert rewards.contact_force_peak(s) == pytest.approx(20.0 + 0.0 + 0.0)


def _body_energy(env):
    w, d = env.world, env.world.data
    return motion_energy(w.body_mass, d.cvel[1:], d.xipos[1:], d.subtree_com[1])


def _contact_force(env):
    return env._reward_state.contact_force.copy()  # per body, the step's peak, the push excluded


@pytest.mark.parametrize("term, read, floor", [("motion_energy_peak", _body_energy, 1.0),
                                               ("contact_force_peak", _contact_force, 100.0)])
def test_peak_terms_sum_to_each_bodys_episode_peak(env, term, read, floor):
    """Each peak term is how far a step raises each body's episode peak; over an episode it sums to
    Σ_bodies max_t x_b (the benchmark metric's per-body peak: body energy, contact force with the ankles counted
    fully), and a new episode starts from no peak."""
    env.set_reward_weights({term: -3.0})
    env.set_progress(1.0)
    for seed in (9, 10):
        env.reset(seed=seed)
        total, values = 0.0, []
        for _ in range(60):  # through the event: pushed or broken, the robot falls
            _, reward, _, _, info = env.step(np.zeros(29, dtype=np.float32))
            assert reward == info["reward_terms"][term] <= 0.0
            total += reward
            values.append(read(env))
        peaks = np.max(values, axis=0)
        assert peaks.sum() > floor and total == pytest.approx(0.02 * -3.0 * peaks.sum())
        if term == "contact_force_peak":
            assert peaks[env.body_weight < 1].sum() > 100.0  # the feet carry the robot: counted in full
    env.set_progress(0.0)
    env.set_reward_weights(dict(rewards.PAPER_WEIGHTS))


def test_import_g1fall_is_enough_for_gymnasium_make():
    """As with other gymnasium packages: ``import g1fall`` registers G1Fall-v0, lazily (no MuJoCo at import)."""
    import subprocess
    import sys

    code = ("import sys, g1fall, gymnasium; assert 'mujoco' not in sys.modules and 'g1fall.learn.env' not in sys.modules; "
            "env = gymnasium.make('G1Fall-v0'); print(type(env.unwrapped).__name__)")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "G1FallEnv"


@pytest.mark.parametrize("holder", ["walker", "dpc"])
def test_late_takeover_starts_the_policy_where_the_detector_fires(holder):
    """With late_takeover_prob 1 the holder keeps control through the event until its rule fires — the walker
    until the fall detector does, as in ``--trigger detector``, or DPC's stiff hold until the release rule does,
    as in ``--trigger hold``: the policy's first observation is the tilted robot, the event began before its
    first step, and the history is the holder's; an event the walker rides out gives an ordinary episode (DPC's
    stiff hold rides out none of these pushes)."""
    cur = CurriculumConfig(walk_start_prob=0.0, break_prob=0.0, late_takeover_prob=1.0, late_takeover_max=1.0,
                           late_takeover_holder=holder)
    rule = load_config(RELEASE_FILE if holder == "dpc" else None)
    env = G1FallEnv(EnvConfig(walker_bank_seconds=1.0, curriculum=cur))
    names = privileged_names()
    env.set_progress(1.0)  # pushes up to 850 N (0.05-0.15 s): the walker rides out about two in three
    late = ordinary = 0
    delays = []
    for seed in range(24):
        obs, info = env.reset(seed=seed)
        if info["takeover_delay"] == 0.0:  # the walker rode it out: an ordinary episode with its event ahead
            ordinary += 1
            assert env.event_tick >= 0
            continue
        late += 1
        assert env.event_tick < 0 and info["takeover_delay"] == pytest.approx(-env.event_tick * env.tick)
        assert obs["privileged"][names.index("time_since_event")] == pytest.approx(info["takeover_delay"], rel=1e-5)
        assert tilt_of(env.world.projected_gravity()) > rule.tilt_min  # the detector fired here
        np.testing.assert_array_equal(obs["obs"], actor_obs(env.world, np.zeros(29)))  # a_{t-1} = 0
        delays.append(info["takeover_delay"])
        for _ in range(3):
            *_, truncated, step_info = env.step(np.zeros(29, dtype=np.float32))
            assert not step_info["unstable"]
    if holder == "walker":
        assert late >= 4 and ordinary >= 4, (late, ordinary)
    else:  # the stiff hold falls under these pushes and its rule lets go within a fifth of a second
        assert late >= 20 and np.median(delays) <= 0.2, (late, delays)


def test_gate_late_takeovers_are_the_failures_the_fault_gate_holds():
    """With ``late_takeover_holder: gate`` a late episode is what the shipped gate hands its network: a failure of
    an actuator outside ``walker_faults`` at a walk it holds at (standing or 0.15 m/s, not 0.4), DPC's stiff hold
    in control until the gate's own release rule fires; a robot the hold keeps up for ``late_takeover_max`` gives
    an ordinary episode (standing and slow walking, the hold keeps up some)."""
    gate, rule = load_gate()
    cur = CurriculumConfig(walk_start_prob=0.0, break_prob=0.0, late_takeover_prob=1.0, late_takeover_max=2.0,
                           late_takeover_holder="gate")
    env = G1FallEnv(EnvConfig(walker_bank_seconds=1.0, curriculum=cur))
    env.set_progress(1.0)
    late = ordinary = 0
    for seed in range(30):
        obs, info = env.reset(seed=seed)
        if info["takeover_delay"] == 0.0:
            ordinary += 1
            continue
        late += 1
        assert env.event[0] == "break" and env.event[1] not in gate.walker_faults, env.event
        assert env.world.alive[JOINT_NAMES.index(env.event[1])] == 0.0  # the policy takes over the broken robot
        assert tilt_of(env.world.projected_gravity()) > rule.tilt_min  # the gate's rule fired here
        np.testing.assert_array_equal(obs["obs"], actor_obs(env.world, np.zeros(29)))  # a_{t-1} = 0
    assert late >= 6 and ordinary >= 3, (late, ordinary)
    assert set(env._late_faults) == {j for j in BREAKABLE if j not in gate.walker_faults}
    assert env._late_bank is WalkerBank.shared(1.0, (0.0, 0.15))  # gate.max_speed 0.2: standing and 0.15 m/s


def test_a_gate_that_holds_nothing_stops_the_config_before_a_run(tmp_path, monkeypatch):
    """``late_takeover_holder: gate`` reads the gate file when the config is loaded: a malformed file, or one whose
    walker_faults leave no failure to hold, is one ConfigError line naming the file, not a worker's traceback."""
    import g1fall.learn.env as env_mod
    block = {"curriculum": {"late_takeover_holder": "gate", "late_takeover_prob": 0.3}}
    assert config_mod.parse(block).curriculum.late_takeover_holder == "gate"  # the shipped gate holds some
    every = tmp_path / "every.yml"
    every.write_text("max_speed: 0.2\nrelease: {}\nwalker_faults: [" + ", ".join(BREAKABLE) + "]\n")
    broken = tmp_path / "broken.yml"
    broken.write_text("max_speed: fast\nrelease: {}\n")
    for path, words in ((every, "holds no failure"), (broken, "max_speed")):
        monkeypatch.setattr(env_mod, "GATE_FILE", path)
        with pytest.raises(config_mod.ConfigError, match=words) as info:
            config_mod.parse(block)
        assert str(path) in str(info.value) and "\n" not in str(info.value)


def test_ankle_contact_weight_is_the_feet_share_of_body_contact():
    """Standing, the feet carry the robot: body_contact at the first step (before the event) comes from the ankle
    links alone, so the default weight 0.1 charges it 1 % of what weight 1 does; the config key reaches the env."""
    assert config_mod.parse({"env": {"ankle_contact_weight": 1.0}}).env_config().ankle_contact_weight == 1.0
    standing = CurriculumConfig(walk_start_prob=0.0)
    envs = [G1FallEnv(EnvConfig(walker_bank_seconds=1.0, curriculum=standing, ankle_contact_weight=w), seed=0)
            for w in (EnvConfig().ankle_contact_weight, 1.0)]
    ankles = [i for i, name in enumerate(envs[0].world.body_names) if "ankle" in name]
    assert len(ankles) == 4 and set(envs[0].body_weight[ankles]) == {0.1} and set(envs[1].body_weight[ankles]) == {1.0}
    assert envs[0].body_weight.sum() == pytest.approx(26.4) and envs[1].body_weight.sum() == 30.0
    terms = []
    for e in envs:
        e.set_reward_weights({"body_contact": -1.0})
        e.reset(seed=3)
        assert e.event_tick > 0  # the first step comes before the event
        terms.append(e.step(np.zeros(29))[4]["reward_terms"]["body_contact"])
    assert terms[1] < -1.0 and terms[0] / terms[1] == pytest.approx(0.01, rel=1e-6)


def test_wrist_contact_weight_scales_the_hands_share_of_body_contact():
    """The wrist links' weight in body_contact (the hands a bracing policy lands on): 1 by default (Table I), the
    config key reaches the env, and the other bodies keep theirs."""
    assert config_mod.parse({"env": {"wrist_contact_weight": 3.0}}).env_config().wrist_contact_weight == 3.0
    envs = [G1FallEnv(EnvConfig(walker_bank_seconds=1.0, wrist_contact_weight=w), seed=0) for w in (1.0, 3.0)]
    names = envs[0].world.body_names
    wrists = [i for i, name in enumerate(names) if "wrist" in name]
    others = [i for i, name in enumerate(names) if "wrist" not in name]
    assert len(wrists) == 6 and set(envs[0].body_weight[wrists]) == {1.0} and set(envs[1].body_weight[wrists]) == {3.0}
    np.testing.assert_array_equal(envs[0].body_weight[others], envs[1].body_weight[others])
    from types import SimpleNamespace

    from g1fall.learn.rewards import body_contact

    force = np.zeros(len(names))
    force[wrists[0]] = force[others[0]] = 10.0  # 10 N on one wrist link and on another body
    charged = [body_contact(SimpleNamespace(body_weight=e.body_weight, contact_force=force)) for e in envs]
    assert charged[1] - charged[0] == pytest.approx((3.0 ** 2 - 1.0) * 10.0 ** 2)


def test_break_reward_weights_replace_the_weights_in_actuator_failures_only():
    """``break_reward_weights`` switch the peak term off in actuator-failure episodes and leave it on in pushes; the
    per-body peak is still tracked there (the push episodes' term reads it)."""
    weights = {**rewards.PAPER_WEIGHTS, "contact_force_peak": -1.0}
    cfg = EnvConfig(walker_bank_seconds=1.0, reward_weights=weights,
                    break_reward_weights={"contact_force_peak": 0.0, "torques": -1.0})
    e = G1FallEnv(cfg, seed=0)
    e.set_progress(1.0)
    seen = set()
    for seed in range(40):
        e.reset(seed=seed)
        kind = e.event[0]
        for _ in range(20):
            _, reward, _, _, info = e.step(np.zeros(29, dtype=np.float32))
        terms = info["reward_terms"]
        assert ("contact_force_peak" in terms) == (kind == "push")
        assert reward == pytest.approx(sum(terms.values()))
        own = -1.0 if kind == "break" else rewards.PAPER_WEIGHTS["torques"]
        assert terms["torques"] == pytest.approx(0.02 * own * rewards.torques(e._reward_state))
        assert e._contact_peak.max() > 0.0  # the feet's standing contact at least
        seen.add(kind)
        if seen == {"push", "break"}:
            break
    assert seen == {"push", "break"}
    with pytest.raises(ValueError, match="unknown reward term 'peak'"):
        G1FallEnv(EnvConfig(walker_bank_seconds=1.0, break_reward_weights={"peak": 0.0}))
