"""The fall detector: its rule on synthetic IMU data, and on real walking and pushes."""

import numpy as np
import pytest

from g1fall.bench.benchmark import AlgorithmSpec, evaluate
from g1fall.bench.deploy import _watch, unperturbed_alarms
from g1fall.bench.detector import DetectorConfig, FallDetector, load_config, tilt_of
from g1fall.bench.scenarios import Grid, configs
from g1fall.sim.robot import World


def gravity(tilt):
    return np.array([np.sin(tilt), 0.0, -np.cos(tilt)])


def test_tilt_of_projected_gravity():
    assert tilt_of(np.array([0, 0, -1.0])) == pytest.approx(0.0)
    assert tilt_of(gravity(0.4)) == pytest.approx(0.4)


def test_rule_on_synthetic_imu():
    det = FallDetector(DetectorConfig(tilt_max=0.6, tilt_min=0.25, tilt_rate_min=1.0, consecutive=2))
    # slow lean to 0.5 rad (0.2 rad/s): never a fall
    assert not any(det.update(gravity(t), np.zeros(3)) for t in np.linspace(0, 0.5, 126))
    det.reset()
    # fast tilt (2 rad/s) past 0.25 rad: fires on the 2nd tick beyond it
    fired = [det.update(gravity(0.04 * k), np.zeros(3)) for k in range(12)]
    assert fired.index(True) == 8  # 0.28 rad at tick 7 (first), tick 8 (second)
    det.reset()
    assert not det.update(gravity(0.7), np.zeros(3)) and det.update(gravity(0.7), np.zeros(3))  # tilt_max, 2 ticks


def test_config_file_is_validated(tmp_path):
    assert load_config().consecutive >= 1
    bad = tmp_path / "d.yml"
    bad.write_text("tilt_maxx: 1\n")
    with pytest.raises(ValueError, match="unknown detector key 'tilt_maxx'"):
        load_config(bad)


def test_detects_a_walking_push_early_and_stays_quiet_walking():
    world, det = World(), FallDetector(load_config())
    cfg = configs("walk-push", Grid(directions=(90.0,), bodies=("torso",), speeds=(0.4,)))[0]
    row = _watch(world, cfg, seed=0, rollout=0, det=det)
    assert row["fell"] and not row["pre_alarm"]
    assert row["latency"] <= 0.2 and row["latency"] < row["touch"]
    assert unperturbed_alarms(world, 0.4, 30.0, det) == 0


def test_trigger_detector_in_evaluate(tmp_path):
    cfgs = configs("walk-push", Grid(directions=(0.0,), bodies=("torso",), speeds=(0.4,)))
    specs = [AlgorithmSpec("dpc"), AlgorithmSpec("dpc", trigger="detector")]
    s = evaluate(cfgs, specs, 1, seed=0, out=tmp_path, workers=1)["walk-push"]
    assert set(s) == {"dpc", "dpc@det"}
    assert s["dpc@det"]["detected_rate"] == 1.0 and 0 < s["dpc@det"]["median_trigger_latency"] <= 0.2
    assert "detected_rate" not in s["dpc"]


def test_under_the_detector_a_push_the_walker_rides_out_drops_no_one(tmp_path):
    """Standing, the fall controllers that wait for the detector stand under the walker, as Baseline does: a
    350 N pulse on the torso that the walker rides out topples DPC taking over at the push (the oracle
    trigger), and leaves dpc@det standing, with Baseline's very rollout (the detector never fired)."""
    cfgs = configs("stance-push", Grid(forces=(350.0,), directions=(90.0,), bodies=("torso",)))
    specs = [AlgorithmSpec("baseline"), AlgorithmSpec("dpc"), AlgorithmSpec("dpc", trigger="detector")]
    s = evaluate(cfgs, specs, 2, seed=0, out=tmp_path, workers=1)["stance-push"]
    assert s["dpc"]["fall_rate"] == 1.0
    assert s["baseline"]["fall_rate"] == 0.0 and s["dpc@det"]["fall_rate"] == 0.0
    assert s["dpc@det"]["detected_rate"] == 0.0
    for metric in ("contact_force", "motion_energy", "actuation_impulse"):
        assert s["dpc@det"][metric] == s["baseline"][metric]


def test_under_the_hold_trigger_dpc_holds_until_the_release_rule_fires():
    """ours@hold: DPC from the failure until the release rule (hyperparams/release.yml) fires. Where it never
    fires the rollout is DPC's own (same fall flag, same damage); where it fires, ours took over after the
    failure, not at it, and sooner than the deployment detector's thresholds would have let go."""
    from g1fall.bench.benchmark import run_config

    cfg = configs("walk-break", Grid(broken=("left_ankle_roll",), speeds=(0.15,)))[0]
    specs = [AlgorithmSpec("dpc"), AlgorithmSpec("ours", trigger="hold")]
    res = run_config(cfg, specs, 4, seed=7)
    assert set(res) == {"dpc", "ours@hold"}
    held, dpc = res["ours@hold"], res["dpc"]
    never = np.isnan(held["trigger_time"])
    assert never.any() and not never.all()  # DPC keeps the robot up in some rollouts of this config (seed 7)
    assert not held["fell"][never].any() and np.array_equal(held["fell"], dpc["fell"])
    assert (held["trigger_time"][~never] > 0).all()
    late = run_config(cfg, specs, 4, seed=7, release=load_config())["ours@hold"]  # detector.yml's thresholds
    assert np.array_equal(np.isnan(late["trigger_time"]), never)
    assert (held["trigger_time"][~never] < late["trigger_time"][~never]).all()


def test_the_detector_defaults_are_hyperparams_detector_yml():
    """DetectorConfig's defaults, which a rule file that leaves a key out gets, are the deployed detector's file
    ``hyperparams/detector.yml`` key for key: the file sets every key, to the default's value."""
    from dataclasses import asdict

    from g1fall.bench.detector import DEFAULT_FILE
    from g1fall.sim.assets import read_yaml

    assert read_yaml(DEFAULT_FILE, "detector config", ValueError) == asdict(DetectorConfig())
    assert load_config() == DetectorConfig()
