"""Each metric against a hand computation on small synthetic arrays."""

import mujoco
import numpy as np
import pytest

from g1fall.bench.metrics import BodyEnergy, actuation_impulse, contact_forces, motion_energy, norm3, upper_mean


def test_upper_mean_is_mean_of_top_five_percent():
    values = np.arange(1, 101, dtype=float).reshape(2, 50, 1)  # 100 samples: top 5 are 96..100
    assert upper_mean(values)[0] == pytest.approx(98.0)
    two = np.stack([np.arange(40.0), np.zeros(40)], axis=-1)  # (S=40, O=2): top ceil(2) = 39, 38
    np.testing.assert_allclose(upper_mean(two), [38.5, 0.0])


def test_upper_mean_of_few_samples_takes_the_max():
    assert upper_mean(np.array([[3.0], [7.0], [5.0]]))[0] == 7.0


def test_actuation_impulse_hand_computed():
    joint_range = np.array([[-1.0, 1.0]] * 5)  # range 2: upper zone q >= 0.9, lower zone q <= -0.9
    q = np.array([0.95, 0.95, -0.95, -0.95, 0.0])
    qd = np.array([2.0, -2.0, -3.0, 3.0, 5.0])
    # into the upper stop: +2 counts; leaving it: 0; into the lower stop: |−3|; leaving: 0; mid-range: 0
    np.testing.assert_allclose(actuation_impulse(q, qd, joint_range), [2.0, 0.0, 3.0, 0.0, 0.0])


def test_motion_energy_translation_and_rotation():
    mass = np.array([2.0, 3.0])
    # body 0: pure translation 1 m/s at the subtree COM; body 1: ω = 2 rad/s about z, 0.5 m from the COM
    cvel = np.array([[0, 0, 0, 1.0, 0, 0], [0, 0, 2.0, 0, 0, 0]])
    xipos = np.array([[0.0, 0, 0], [0.5, 0, 0]])
    com = np.zeros(3)
    np.testing.assert_allclose(motion_energy(mass, cvel, xipos, com), [0.5 * 2 * 1.0, 0.5 * 3 * 1.0**2])


def test_motion_energy_matches_mj_objectvelocity(world):
    world.reset()
    d, m = world.data, world.model
    d.qvel[:] = np.random.default_rng(0).normal(0, 0.5, m.nv)
    mujoco.mj_forward(m, d)
    v6 = np.zeros(6)
    expected = []
    for b in range(1, m.nbody):
        mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_BODY, b, v6, 0)  # world frame, at xipos
        expected.append(0.5 * m.body_mass[b] * v6[3:] @ v6[3:])
    got = motion_energy(world.body_mass, d.cvel[1:], d.xipos[1:], d.subtree_com[1])
    np.testing.assert_allclose(got, expected, rtol=1e-10, atol=1e-12)


def test_hands_first_rate_hand_computed():
    from g1fall.bench.benchmark import hands_first_rate

    nan = np.nan
    critical = np.array([0.5, 0.5, nan, 0.4, nan])
    hands = np.array([0.3, 0.7, 0.2, nan, nan])  # first: hands first; 2nd: torso first; 3rd: hands only;
    # 4th: torso only; 5th: nothing touched (left out)
    assert hands_first_rate(critical, hands) == pytest.approx(2 / 4)
    assert np.isnan(hands_first_rate(np.array([nan]), np.array([nan])))


def test_norm3_is_numpys_norm_bit_for_bit():
    # Recorder.finish uses norm3 for speed; the committed results were computed with np.linalg.norm
    rng = np.random.default_rng(0)
    x = rng.normal(size=(200, 30, 3)) * rng.lognormal(size=(200, 30, 1)) * 100
    x[0, 0] = 0.0
    assert np.array_equal(norm3(x), np.linalg.norm(x, axis=-1))
    assert norm3(np.array([3.0, 4.0, 12.0])) == 13.0


def test_body_energy_is_motion_energy_bit_for_bit():
    # the training env's in-place twin of the benchmark metric: the reward must penalise exactly the metric
    rng = np.random.default_rng(1)
    mass, cvel = rng.lognormal(size=30), rng.normal(size=(30, 6)) * 3
    xipos, com = rng.normal(size=(30, 3)), rng.normal(size=3)
    energy = BodyEnergy(mass, cvel, xipos, com)
    assert np.array_equal(energy(), motion_energy(mass, cvel, xipos, com))
    cvel[:] = rng.normal(size=(30, 6))  # views: the next call reads the new velocities
    assert np.array_equal(energy(), motion_energy(mass, cvel, xipos, com))


@pytest.mark.parametrize("cone", ["pyramidal", "elliptic"])
def test_contact_forces_equal_mj_contactforce_for_every_condim(cone):
    """Boxes of condim 1, 3, 4 and 6 on a plane, each touching it through an explicit contact pair of anisotropic
    friction (the two tangent coefficients differ), sliding and spinning: the vectorised decode of every contact,
    in the world frame, equals mj_contactForce's (the G1 has only condim 3 and a pyramidal cone: this covers the
    rest)."""
    boxes = "".join(
        f'<body pos="{x} 0 0.1"><freejoint/><geom name="b{c}" type="box" size="0.1 0.1 0.1" mass="{1 + x}" '
        f'contype="0" conaffinity="0"/></body>' for x, c in zip((0, 1, 2, 3), (1, 3, 4, 6)))
    pairs = "".join(f'<pair geom1="plane" geom2="b{c}" condim="{c}" friction="1 0.3 0.01 0.001 0.001"/>'
                    for c in (1, 3, 4, 6))
    m = mujoco.MjModel.from_xml_string(
        f'<mujoco><option cone="{cone}"/><worldbody><geom name="plane" type="plane" size="5 5 .1"/>{boxes}'
        f'</worldbody><contact>{pairs}</contact></mujoco>')
    d = mujoco.MjData(m)
    d.qvel[0::6], d.qvel[1::6] = 0.5, 0.3  # slide along x and y: both tangent forces are not zero
    d.qvel[5::6] = 2.0  # and spin: the torsional/rolling rows of condim 4 and 6 carry force too
    for _ in range(30):
        mujoco.mj_step(m, d)
    con, f6 = d.contact, np.zeros(6)
    assert set(con.dim) == {1, 3, 4, 6}
    ref = np.zeros((d.ncon, 3))
    for i in range(d.ncon):
        mujoco.mj_contactForce(m, d, i, f6)
        ref[i] = con.frame[i].reshape(3, 3).T @ f6[:3]
    got = contact_forces(con.geom, con.efc_address, con.dim, con.frame, con.friction[:, :2], d.efc_force,
                         cone == "elliptic")
    np.testing.assert_allclose(got, ref, rtol=1e-12, atol=1e-9)
    assert np.abs(ref[:, :2]).max() > 0.1 and np.abs(ref[:, 2]).max() > 5  # friction and normal force both decoded
