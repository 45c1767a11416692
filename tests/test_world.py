"""The world with real physics: standing, falling, walking, pushes, broken actuators, contact forces."""

import mujoco
import numpy as np
import pytest

from g1fall.bench.controllers import DPC, ZTC, Walker
from g1fall.bench.metrics import Recorder
from g1fall.bench.rollout import n_ticks, record_window, tick
from g1fall.bench.scenarios import command_for_speed
from g1fall.sim.robot import DEFAULT_POSE, JOINT_NAMES, World


def run(world, ctrl, seconds, on_tick=None):
    for k in range(n_ticks(world, seconds)):
        if on_tick:
            on_tick(k)
        tick(world, ctrl)


def pelvis_z(world):
    return world.data.xipos[world.pelvis_id, 2]


def dpc_window(world, push=None):
    """DPC holds a fresh stand for 0.5 s, then ``world.push(*push)`` (if any) and the recorded window."""
    world.reset()
    dpc = DPC()
    run(world, dpc, 0.5)
    if push:
        world.push(*push)
    return record_window(world, dpc)


def test_unpushed_dpc_stands_three_seconds(world):
    world.reset()
    lowest = []
    run(world, DPC(), 3.0, on_tick=lambda k: lowest.append(pelvis_z(world)))
    assert min(lowest) > 0.65
    roll, pitch = world.roll_pitch()
    assert abs(roll) < 0.1 and abs(pitch) < 0.1


def test_ztc_falls_within_two_seconds(world):
    world.reset()
    run(world, ZTC(), 2.0)
    assert pelvis_z(world) < 0.4


def test_750n_torso_push_topples_dpc(world):
    arrays, unstable = dpc_window(world, ("torso", 750.0, 0.0, 0.2))
    assert not unstable
    assert bool(arrays["fell"])
    assert pelvis_z(world) < 0.4


def test_push_is_excluded_from_contact_force(world):
    world.reset()
    run(world, DPC(), 0.5)
    world.push("pelvis", 300.0, np.pi / 2, 0.2)
    world.step(DEFAULT_POSE, *DPC().act(world)[1:])
    rec = Recorder(world, 1)
    rec.record()
    total = np.linalg.norm(rec.body_forces()[0][0].sum(axis=0))
    # during a 300 N push the floor still carries about m·g: the push itself is not a contact force
    assert abs(total - world.total_mass * 9.81) < 0.2 * world.total_mass * 9.81


def test_standing_contact_forces_sum_to_weight(world):
    world.reset()
    run(world, DPC(), 1.0)
    rec = Recorder(world, 1)
    world.step(*DPC().act(world))
    rec.record()
    weight = world.total_mass * -world.model.opt.gravity[2]
    total, floor = rec.body_forces()
    assert abs(total[0][:, 2].sum() - weight) < 0.02 * weight
    # standing, every contact is a foot on the floor: the floor share is all of it
    np.testing.assert_allclose(floor[0], total[0], atol=1e-6)


def test_contact_decode_matches_mujoco_during_a_fall(world):
    """Decoded from the recorded efc forces, the floor force per body equals mj_contactForce's and the total
    equals mj_rnePostConstraint's cfrc_ext minus the push (a push runs through the fall); a recorder whose
    contact buffers start too small (one contact, one constraint row) grows them and decodes the same bits."""
    world.reset()
    rec = Recorder(world, 400)
    small = type("SmallRecorder", (Recorder,), {"CONTACTS_PER_STEP": 1, "EFC_PER_STEP": 1})(world, 400)
    ref = np.zeros((400, world.model.nbody - 1, 3))
    ref_total = np.zeros_like(ref)
    m, d, f6 = world.model, world.data, np.zeros(6)
    ztc, pushed = ZTC(), 0.0
    world.push("torso", 300.0, 0.5, 0.5)
    for t in range(400):
        world.step(*ztc.act(world))
        rec.record()
        small.record()
        mujoco.mj_rnePostConstraint(m, d)
        ref_total[t] = d.cfrc_ext[1:, 3:] - d.xfrc_applied[1:, :3]
        pushed = max(pushed, np.abs(d.xfrc_applied).max())
        for i in range(d.ncon):
            c = d.contact[i]
            if c.efc_address < 0 or world.floor_geom not in c.geom:
                continue
            mujoco.mj_contactForce(m, d, i, f6)
            fw = c.frame.reshape(3, 3).T @ f6[:3]
            robot = c.geom[1] if c.geom[0] == world.floor_geom else c.geom[0]
            ref[t, m.geom_bodyid[robot] - 1] += fw if c.geom[0] == world.floor_geom else -fw
    total, floor = rec.body_forces()
    np.testing.assert_allclose(floor, ref, atol=1e-6)
    np.testing.assert_allclose(total, ref_total, atol=1e-6)
    assert np.abs(ref).max() > 100  # the fall did produce impacts
    assert np.abs(total - floor).max() > 1  # and self contacts, which only the total holds
    assert pushed > 100  # cfrc_ext held the push at those steps: the decode has none of it
    assert small._n_contacts == rec._n_contacts > 400 and small._efc_offset > 400  # past the initial capacity
    for key, value in rec.finish().items():
        np.testing.assert_array_equal(small.finish()[key], value, err_msg=key)


def test_walker_walks_at_0_4_mps_for_5_s(world):
    world.reset()
    walker = Walker("fastsac", vx=command_for_speed(0.4))
    walker.reset(world)
    xy = []
    run(world, walker, 7.0, on_tick=lambda k: xy.append(world.data.qpos[:2].copy()))
    speed = np.linalg.norm(xy[-1] - xy[100]) / (len(xy) - 101) / world.control_dt
    assert pelvis_z(world) > 0.65  # still up after 7 s
    assert abs(speed - 0.4) < 0.06


def test_broken_left_knee_while_walking_falls(world):
    world.reset()
    walker = Walker("fastsac", vx=command_for_speed(0.4))
    walker.reset(world)
    run(world, walker, 2.0)
    assert pelvis_z(world) > 0.65
    world.break_actuator("left_knee")
    run(world, walker, 2.0)
    assert pelvis_z(world) < 0.45


def test_broken_actuator_outputs_zero_torque(world):
    world.reset()
    world.break_actuator("right_ankle_pitch")
    world.step(DEFAULT_POSE + 0.3, *DPC().act(world)[1:])
    assert world.data.actuator_force[10] == 0.0
    assert np.count_nonzero(world.data.actuator_force) == 28
    world.repair()
    world.step(DEFAULT_POSE + 0.3, *DPC().act(world)[1:])
    assert world.data.actuator_force[10] != 0.0


def test_feedforward_adds_to_the_pd_law_until_broken_or_repaired(world):
    """set_feedforward (the sim bridge's tau_ff + Kd dq*): added to the PD torque, zero on a broken actuator, and
    gone after repair."""
    world.reset()
    q = world.q.copy()
    world.set_feedforward(np.arange(1.0, 30.0))
    world.step(q, 0.0, 0.0)
    np.testing.assert_allclose(world.data.actuator_force, np.minimum(np.arange(1.0, 30.0), world.effort_limit))
    world.break_actuator("left_knee")
    world.step(q, 0.0, 0.0)
    assert world.data.actuator_force[JOINT_NAMES.index("left_knee")] == 0.0
    assert np.count_nonzero(world.data.actuator_force) == 28
    world.repair()
    world.step(q, 0.0, 0.0)
    np.testing.assert_array_equal(world.data.actuator_force, 0.0)


def test_torque_is_clipped_at_effort_limit(world):
    world.reset()
    world.step(DEFAULT_POSE + 2.0, 1e4, 0.0)
    np.testing.assert_allclose(world.data.actuator_force, world.effort_limit)


def test_pd_law_torque_below_the_limit(world):
    world.reset()
    world.data.qvel[6:] = 0.1
    q, qd = world.q.copy(), world.qd.copy()
    kp, kd = np.full(29, 20.0), np.full(29, 2.0)
    target = DEFAULT_POSE + 0.05
    world.step(target, kp, kd)
    np.testing.assert_allclose(world.data.actuator_force, kp * (target - q) - kd * qd, rtol=1e-9)


def test_floor_priority_gives_floor_friction():
    w = World()
    feet = w.model.geom_priority[w.model.geom_type == mujoco.mjtGeom.mjGEOM_SPHERE]
    assert w.model.geom_priority[w.floor_geom] > feet.max()


def test_untrained_crouch_policy_is_a_soft_crouch_that_falls_with_less_energy(world):
    """a = 0 under env.crouch / leg_gain_scale is the policy's starting point: a soft crouch (Actuation)."""
    from g1fall.bench.benchmark import AlgorithmSpec, run_config
    from g1fall.bench.controllers import LearnedPolicy
    from g1fall.bench.scenarios import find_config
    from g1fall.contract import CROUCH_DIRECTION, Actuation, fall_pd_gains
    from g1fall.sim.robot import NJ

    actuation = Actuation(crouch=1.2, leg_gain_scale=0.1)
    prior = LearnedPolicy(lambda history: np.zeros(NJ), actuation)
    prior.reset(world)
    target, kp, _ = prior.act(world)
    knee = [i for i, n in enumerate(JOINT_NAMES) if n.endswith("knee")]
    np.testing.assert_allclose(target[knee], DEFAULT_POSE[knee] + 1.2)  # knees bend by the crouch depth
    np.testing.assert_allclose(target - DEFAULT_POSE, 1.2 * CROUCH_DIRECTION)
    full = fall_pd_gains()[0]
    np.testing.assert_allclose(kp[knee], 0.1 * full[knee])  # soft legs
    np.testing.assert_allclose(kp[-1], full[-1])  # stiff arms
    # falling lower and softer: less motion energy than DPC's stiff default pose (measured 0.89x and 0.48x
    # with the old constant 0.2 s push, which this check keeps; under the default 0.1 s half-sine pulse the
    # 750 N side push gives the crouch 1.06x DPC's energy)
    from dataclasses import replace

    for scenario, key, ratio in (("stance-push", "750N_90deg_torso", 0.95), ("walk-break", "left_knee_0.4mps", 0.7)):
        cfg = replace(find_config(scenario, key), push_duration=0.2, push_profile="constant")
        res = run_config(cfg, [AlgorithmSpec("dpc"), AlgorithmSpec("ours", prior)], 1, 0, world=world)
        assert res["ours"]["motion_energy"].mean() < ratio * res["dpc"]["motion_energy"].mean(), key


def test_head_push_0_2s_inverts_dpc_and_unpushed_stand_does_not(world):
    # the old default (a constant 750 N for 0.2 s, 150 N·s) at the head somersaults a stiff DPC robot
    arrays, unstable = dpc_window(world, ("head", 750.0, 0.0, 0.2))
    assert not unstable and bool(arrays["fell"])
    assert bool(arrays["inverted"])
    assert 0.0 < float(arrays["inverted_time"]) < 1.5
    arrays, _ = dpc_window(world)
    assert not bool(arrays["inverted"]) and np.isnan(arrays["inverted_time"])
    assert not bool(arrays["fell"])


def test_half_sine_push_delivers_its_impulse(world):
    # force·sin(π t / T) over T: impulse 2/π·F·T and peak F; a constant push: F·T
    for profile, impulse in (("half-sine", 2 / np.pi * 550.0 * 0.1), ("constant", 550.0 * 0.1)):
        world.reset()
        world.push("pelvis", 550.0, np.pi / 2, 0.1, profile=profile)
        applied = []
        for _ in range(40):
            world.step(DEFAULT_POSE, *DPC().act(world)[1:])
            applied.append(world.data.xfrc_applied[world.pelvis_id, 1])
        # xfrc_applied holds the force of the step just taken until the push ends
        assert abs(sum(applied) * world.dt - impulse) < 0.01 * impulse, profile
        assert max(applied) <= 550.0 + 1e-9 and not world.pushing
    with pytest.raises(ValueError, match="unknown push profile 'ramp'; accepted: constant, half-sine"):
        world.push("torso", 100.0, 0.0, 0.1, profile="ramp")


def test_sensors_off_leave_the_trajectory_bit_identical():
    # World switches the model's unread IMUs off for speed; the dynamics must not see it
    from g1fall.contract import fall_pd_gains

    off = World()
    assert off.model.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_SENSOR
    on = World()
    on.model.opt.disableflags &= ~int(mujoco.mjtDisableBit.mjDSBL_SENSOR)
    kp, kd = fall_pd_gains()
    for w in (off, on):
        w.reset()
        w.push("torso", 500.0, 0.5, 0.1, "half-sine")
        for _ in range(300):
            w.step(DEFAULT_POSE, kp * 0.2, kd)
    assert np.array_equal(off.data.qpos, on.data.qpos) and np.array_equal(off.data.qvel, on.data.qvel)
    assert on.data.sensordata.any() and not off.data.sensordata.any()
    assert off.data.xipos[off.pelvis_id, 2] < 0.5  # it fell: contacts and the push were exercised
