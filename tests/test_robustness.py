"""Physics shifts (the robustness benchmark): each changes what it should, and the nominal robot is today's."""


import numpy as np
import pytest

from g1fall.bench import benchmark, scenarios
from g1fall.bench.controllers import DPC
from g1fall.sim.robot import NJ, PhysicsShift, World


def _feet_slide(world: World, friction: float) -> float:
    """Mean horizontal foot travel during a 500 N, 0.2 s pelvis push on a DPC-held robot."""
    world.apply_shift(PhysicsShift(friction=friction))
    world.reset()
    dpc = DPC()
    for _ in range(200):
        world.step(*dpc.act(world))
    feet = [world.body_id(f"{side}_ankle_roll_link") for side in ("left", "right")]
    start = world.data.xpos[feet][:, :2].copy()
    world.push("pelvis", 500.0, 0.0, 0.2, "constant")
    for _ in range(60):
        world.step(*dpc.act(world))
    return float(np.linalg.norm(world.data.xpos[feet][:, :2] - start, axis=1).mean())


def test_low_friction_lets_a_pushed_robot_slide_farther(world):
    low, nominal = _feet_slide(world, 0.4), _feet_slide(world, 0.8)  # measured 0.18 m / 0.11 m
    world.apply_shift(PhysicsShift())
    assert low > 1.3 * nominal, (low, nominal)


def test_latency_delays_the_first_target_change_by_whole_physics_steps(world):
    world.apply_shift(PhysicsShift(latency_ms=40.0))  # 40 ms = 8 steps of 5 ms
    world.reset()
    kp, kd = DPC().kp, DPC().kd
    a, b = np.zeros(NJ), np.full(NJ, 0.1)
    for _ in range(20):
        world.step(a, kp, kd)
    applied = []
    for _ in range(10):
        world.step(b, kp, kd)
        applied.append(float(world.data.ctrl[0]))
    world.apply_shift(PhysicsShift())
    assert applied[:8] == [0.0] * 8 and applied[8] == pytest.approx(0.1)


def test_motor_strength_scales_the_clipped_torque(world):
    torques = []
    for strength in (1.0, 0.5):
        world.apply_shift(PhysicsShift(motor_strength=strength))
        world.reset()
        kp, kd = DPC().kp, DPC().kd
        world.step(np.full(NJ, 3.0), kp, kd)  # far beyond every joint: every motor saturates
        torques.append(np.abs(world.data.actuator_force).copy())
    world.apply_shift(PhysicsShift())
    np.testing.assert_allclose(torques[1], 0.5 * torques[0], rtol=1e-9)
    np.testing.assert_allclose(torques[0], world.effort_limit, rtol=1e-9)


def test_gain_scale_and_torso_mass_reach_the_model(world):
    world.apply_shift(PhysicsShift(gain_scale=0.81, torso_mass_offset=3.0))
    m0 = World().model.body_mass[world.torso_id]
    world.set_gains(DPC().kp, DPC().kd)
    assert world.model.actuator_gainprm[3, 0] == pytest.approx(0.81 * DPC().kp[3])
    assert world.model.actuator_biasprm[3, 2] == pytest.approx(-0.9 * DPC().kd[3])
    assert world.model.body_mass[world.torso_id] == pytest.approx(m0 + 3.0)
    world.apply_shift(PhysicsShift())
    assert world.model.body_mass[world.torso_id] == m0


# DPC's row for stance-push 350N_45deg_pelvis in the committed evaluation of the shipped policy (4 rollouts, seed 0;
# `g1fall evaluate` writes configs.csv with 6 significant digits)
COMMITTED_DPC = {"contact_force": "66.612", "motion_energy": "4.42478", "actuation_impulse": "0"}


def test_nominal_reproduces_the_committed_results_and_shifts_are_paired(world):
    cfg = scenarios.configs("stance-push")[5]
    assert cfg.id == "350N_45deg_pelvis"
    committed = COMMITTED_DPC
    world.apply_shift(PhysicsShift(friction=0.4, latency_ms=20.0))  # a shifted world is restored by run_config
    res = benchmark.run_config(cfg, [benchmark.AlgorithmSpec("dpc")], 4, 0, world=world)["dpc"]
    for m in ("contact_force", "motion_energy", "actuation_impulse"):  # configs.csv keeps 6 significant digits
        assert f"{res[m].mean():.6g}" == committed[m], m
    shifted = scenarios.configs("stance-push", scenarios.Grid(forces=(cfg.force,), directions=(cfg.direction,),
                                                              bodies=(cfg.body,), shifts=scenarios.ROBUSTNESS_SHIFTS))
    assert len(shifted) == 11 and shifted[1].id == f"{cfg.id}@friction0.4" and shifted[1].group == "stance-push@friction0.4"
    for c in shifted:  # the same noise, event time and push on every robot
        assert c.seed(0, 2).entropy == cfg.seed(0, 2).entropy and c.seed(0, 2).spawn_key == cfg.seed(0, 2).spawn_key


@pytest.mark.parametrize("kwargs, message", [
    ({"friction": 0.0}, "bad friction 0.0"), ({"motor_strength": -1.0}, "bad motor-strength -1.0"),
    ({"latency_ms": -5.0}, "bad latency-ms -5.0"), ({"gain_scale": float("nan")}, "bad gain-scale nan"),
    ({"torso_mass_offset": 99.0}, "bad torso-mass-offset 99.0"),
])
def test_unphysical_shifts_are_refused(kwargs, message):
    with pytest.raises(ValueError, match=message):
        PhysicsShift(**kwargs)


def test_robustness_run_summarises_per_shift_and_reports(tmp_path):
    from g1fall.bench.report import report, robustness_markdown

    grid = scenarios.Grid(forces=(550.0,), directions=(0.0, 90.0), bodies=("torso",),
                          shifts=(PhysicsShift(), PhysicsShift(latency_ms=40.0)))
    cfgs = scenarios.configs("stance-push", grid)
    s = benchmark.evaluate(cfgs, [benchmark.AlgorithmSpec("dpc"), benchmark.AlgorithmSpec("ours")], 1, 0, tmp_path)
    assert set(s) == {"stance-push", "stance-push@latency40ms"}
    assert s["stance-push"]["dpc"]["contact_force"] == s["stance-push@latency40ms"]["dpc"]["contact_force"]  # fixed target
    table = robustness_markdown(s)
    assert "| stance-push | latency40ms | +0% / " in table and "| stance-push | nominal (N, J) |" in table
    report(tmp_path, tmp_path / "r")
    assert (tmp_path / "r" / "robustness.png").is_file()
