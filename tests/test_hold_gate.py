"""The fault gate (:class:`g1fall.contract.FaultGate`): a policy file that carries one leaves the walker in control after
a fault it names (until the fall detector fires), meets another actuator fault at a slow walk with DPC's stiff hold
until the release rule fires, and every other event with its network at once; its a = 0 controller (the crouch) sits
behind the same gate; the file's metadata and ``g1fall export --hold-gate``."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import onnx
import pytest

from g1fall.bench import benchmark
from g1fall.bench.benchmark import AlgorithmSpec
from g1fall.bench.controllers import LearnedPolicy, PolicyError
from g1fall.bench.detector import GATE_FILE, RELEASE_FILE, DetectorConfig, as_dict, load_config, load_gate
from g1fall.bench.scenarios import find_config
from g1fall.contract import FaultGate, gate_metadata
from g1fall.learn.export import export
from g1fall.sim.assets import shipped_policy

GATE_KEYS = ("hold_gate", "hold_release_rule", "hold_target", "hold_kp", "hold_kd")
REPO = Path(__file__).resolve().parents[1]


def _rewrite(dst: Path, add: dict[str, str] | None = None, drop: tuple[str, ...] = GATE_KEYS) -> str:
    """The shipped network with its metadata edited: the ``drop`` keys gone, the ``add`` keys set."""
    model = onnx.load(str(shipped_policy()))
    keep = [(p.key, p.value) for p in model.metadata_props if p.key not in drop and p.key not in (add or {})]
    del model.metadata_props[:]
    for key, value in [*keep, *(add or {}).items()]:
        entry = model.metadata_props.add()
        entry.key, entry.value = key, value
    onnx.save(model, str(dst))
    return str(dst)


def _shipped_gate() -> tuple[FaultGate, dict]:
    gate, rule = load_gate()
    return gate, as_dict(rule)


@pytest.fixture(scope="module")
def files(tmp_path_factory) -> tuple[str, str]:
    """(the shipped network without a gate, the same network with a 0.2 m/s gate)."""
    folder = tmp_path_factory.mktemp("gate")
    gate = gate_metadata(*_shipped_gate())
    return _rewrite(folder / "plain.onnx"), _rewrite(folder / "gated.onnx", add=gate)


def test_the_gate_holds_faults_at_a_slow_walk_only():
    gate, rule = load_gate()  # hyperparams/hold_gate.yml, the shipped policy's
    ankles = ("left_ankle_pitch", "left_ankle_roll", "right_ankle_pitch", "right_ankle_roll")
    assert gate == FaultGate(0.2, ankles) and GATE_FILE.name == "hold_gate.yml"
    assert rule == DetectorConfig(tilt_max=0.3, tilt_min=0.1, tilt_rate_min=0.3, consecutive=1)
    plain = FaultGate(0.2)
    assert [plain.route("left_knee", v) for v in (0.0, 0.15, 0.2)] == ["hold"] * 3
    assert [plain.route("left_knee", v) for v in (0.25, 0.75)] == ["network"] * 2
    assert plain.route("", 0.15) == plain.route("", 0.0) == "network"  # pushes never
    assert FaultGate.from_json(gate.to_json()) == gate
    assert plain.to_json() == '{"max_speed": 0.2}'  # what a version-4 file carries
    for text in ("{", "[0.2]", '{"max_speed": -0.1}', '{"max_speed": 0.2, "x": 1}', '{"max_speed": "fast"}',
                 '{"walker_faults": []}', '{"max_speed": 0.2, "walker_faults": ["left_elbow"]}',
                 '{"max_speed": 0.2, "walker_faults": "left_knee"}'):
        with pytest.raises(ValueError, match="hold_gate|max_speed|walker_faults"):
            FaultGate.from_json(text)


def test_the_walker_route_comes_before_the_hold_and_leaves_pushes_alone():
    gate = FaultGate(0.2, ("left_ankle_pitch", "right_ankle_roll"))
    assert [gate.route("left_ankle_pitch", v) for v in (0.1, 0.4, 0.75)] == ["walker"] * 3
    assert gate.route("right_ankle_roll", 0.15) == "walker" and gate.route("left_ankle_roll", 0.15) == "hold"
    assert gate.route("right_knee", 0.75) == "network" and gate.route("", 0.0) == "network"
    assert FaultGate.from_json(gate.to_json()) == gate
    assert json.loads(gate.to_json()) == {"max_speed": 0.2, "walker_faults": ["left_ankle_pitch", "right_ankle_roll"]}
    with pytest.raises(ValueError, match="names an actuator twice"):
        FaultGate(0.2, ("left_knee", "left_knee"))


def test_gate_files_and_metadata_are_checked(tmp_path, files):
    bad = tmp_path / "gate.yml"
    release = "release: {tilt_max: 0.3}\n"
    for text, message in (("max_speed: -1\n" + release, "bad hold gate max_speed -1"),
                          ("speed: 0.2\n" + release, r"expected a mapping of max_speed .* got \['release', 'speed'\]"),
                          ("max_speed: 0.2\nrelease: {tilt_max: -2}\n", r"bad detector key 'tilt_max' -2 in .*\(release\)"),
                          (release + "max_speed: 0.2\nwalker_faults: [left_wrist]\n",
                           r"gate.yml: bad hold gate walker_faults entry 'left_wrist'; accepted: left_hip_pitch"),
                          (release + "max_speed: 0.2\nwalker: [left_knee]\n", r"got \['max_speed', 'release', 'walker'\]"),
                          (release + "max_speed: 0.2\nwalker_faults: 0\n", "bad hold gate walker_faults 0; accepted: a list"),
                          ("max_speed: [1\n", "not valid YAML")):
        bad.write_text(text)
        with pytest.raises(ValueError, match=message):
            load_gate(bad)
    plain, gated = (LearnedPolicy.from_onnx(f) for f in files)
    assert plain.hold_gate is None and gated.hold_gate == load_gate()[0]
    assert gated.release_rule == load_gate()[1] != load_config(RELEASE_FILE)  # the gate's own rule
    rule_missing = _rewrite(tmp_path / "norule.onnx", add={"hold_gate": FaultGate(0.2).to_json()})
    with pytest.raises(PolicyError, match="has a hold_gate but no readable hold_release_rule"):
        LearnedPolicy.from_onnx(rule_missing)
    broken = _rewrite(tmp_path / "broken.onnx", add={**gate_metadata(FaultGate(0.2), {}), "hold_gate": "{}"})
    with pytest.raises(PolicyError, match="bad metadata: hold_gate"):
        LearnedPolicy.from_onnx(broken)
    # the rule in the metadata is held to the limits of a rule file: one line naming the key and the accepted range
    for rule, message in (({"tilt_max": -2.0}, r"bad detector key 'tilt_max' -2.0 in .*hold_release_rule metadata"),
                          ({"speed": 1.0}, r"unknown detector key 'speed' in .*; accepted: tilt_max"),
                          ({"tilt_max": 0.1, "tilt_min": 0.3}, "tilt_min 0.3 > tilt_max 0.1"),
                          ([0.3], "expected a mapping of detector keys")):
        out = _rewrite(tmp_path / "badrule.onnx", add=gate_metadata(FaultGate(0.2), {}) | {
            "hold_release_rule": json.dumps(rule)})
        with pytest.raises(PolicyError, match=message):
            LearnedPolicy.from_onnx(out)


def _rollouts(cfg_id: str, scenario: str, specs: list[AlgorithmSpec], n: int = 2) -> dict[str, dict[str, np.ndarray]]:
    """``--trigger hold`` released by the gate's rule, so that its rollouts are the gated ones."""
    return benchmark.run_config(find_config(scenario, cfg_id), specs, n, seed=3, release=load_gate()[1])


def test_a_gated_policy_holds_a_slow_fault_where_dpc_stands_and_meets_the_rest_at_once(files):
    """Left hip yaw at 0.15 m/s, seed 3: DPC's hold keeps both rollouts up and the network taking over at the failure
    drops both; the gated file is the ungated one behind ``--trigger hold`` there, rollout for rollout, and the
    ungated one at the event after a faster fault and after a push (``--trigger hold`` here with the gate's rule)."""
    plain, gated = files
    specs = benchmark.with_a0_controllers([AlgorithmSpec("ours", plain), AlgorithmSpec("ours", plain, trigger="hold"),
                                   AlgorithmSpec("gated", gated, kind="learned"), AlgorithmSpec("dpc"),
                                   AlgorithmSpec("crouch"), AlgorithmSpec("crouch", trigger="hold")])
    assert [s.label for s in specs][-1] == "gated-a0"  # the crouch behind the same gate joins every table
    slow = _rollouts("left_hip_yaw_0.15mps", "walk-break", specs)
    assert not slow["dpc"]["fell"].any() and slow["ours"]["fell"].all()
    assert not slow["gated"]["fell"].any() and not slow["gated-a0"]["fell"].any()
    for held, plain_held in (("gated", "ours@hold"), ("gated-a0", "crouch@hold")):
        for key in ("contact_force", "motion_energy", "actuation_impulse", "fell", "trigger_time"):
            np.testing.assert_array_equal(slow[held][key], slow[plain_held][key])
    fast = _rollouts("left_knee_0.4mps", "walk-break", specs, n=1)
    push = _rollouts("550N_90deg_head", "stance-push", specs, n=1)
    for res in (fast, push):
        for held, at_event in (("gated", "ours"), ("gated-a0", "crouch")):
            for key in ("contact_force", "motion_energy", "fell", "trigger_time"):
                np.testing.assert_array_equal(res[held][key], res[at_event][key])
    assert np.isfinite(fast["ours@hold"]["trigger_time"]).all()  # --trigger hold would have held this fault


def test_replay_runs_the_gate_as_the_benchmark_does(world, files):
    _, gated = files
    cfg = find_config("walk-break", "left_hip_yaw_0.15mps")
    spec = AlgorithmSpec("gated", gated, kind="learned")
    arrays = benchmark.replay(cfg, spec, 3, 0, world)
    ref = benchmark.run_config(cfg, [spec], 1, seed=3)["gated"]
    assert not arrays["fell"] and not ref["fell"][0]
    ankle = find_config("walk-break", "left_ankle_pitch_0.4mps")  # the walker route: the walker's rollout, up
    arrays = benchmark.replay(ankle, spec, 3, 0, world)
    ref = benchmark.run_config(ankle, [spec], 1, seed=3)["gated"]
    assert not arrays["fell"] and not ref["fell"][0]
    np.testing.assert_allclose(arrays["contact_force"], ref["contact_force_per_step"], rtol=1e-6, atol=1e-4)


def test_export_writes_the_gate_and_refuses_a_bad_gate_file(tiny_runs, tmp_path):
    """``--hold-gate`` adds the gate, its release rule and the hold's command to the metadata and leaves the network
    as it is (a tiny trained run's checkpoint, exported with and without the gate)."""
    run, out, plain_file = tiny_runs["push"], tmp_path / "gated.onnx", tmp_path / "plain.onnx"
    cmd = [sys.executable, "-c", "from g1fall_cli.main import main; main()", "export", str(run), "--steps", "256",
           "--onnx"]
    done = subprocess.run([*cmd, str(out), "--hold-gate", str(GATE_FILE)], cwd=REPO, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    export(run, plain_file, 256)  # what the command does without --hold-gate
    meta = {p.key: p.value for p in onnx.load(str(out)).metadata_props}
    assert json.loads(meta["hold_gate"]) == json.loads(load_gate()[0].to_json()) and meta["g1fall_version"] == "6"
    assert json.loads(meta["hold_gate"])["walker_faults"] == list(load_gate()[0].walker_faults)
    assert json.loads(meta["hold_release_rule"]) == as_dict(load_gate()[1])
    plain_meta = {p.key: p.value for p in onnx.load(str(plain_file)).metadata_props}
    assert not set(GATE_KEYS) & set(plain_meta) and set(GATE_KEYS) <= set(meta)
    assert {k: v for k, v in meta.items() if k not in GATE_KEYS} == plain_meta  # the gate's keys are all it adds
    policy, plain = LearnedPolicy.from_onnx(out), LearnedPolicy.from_onnx(plain_file)
    assert policy.hold_gate == load_gate()[0] and plain.hold_gate is None
    history = np.random.default_rng(0).normal(size=(1, 10, 92)).astype(np.float32)
    np.testing.assert_array_equal(policy._run(history), plain._run(history))  # the same network
    bad = tmp_path / "bad.yml"
    bad.write_text("max_speed: fast\n")
    done = subprocess.run([*cmd, str(tmp_path / "x.onnx"), "--hold-gate", str(bad)], cwd=REPO, capture_output=True,
                          text=True)
    assert done.returncode == 2 and "Traceback" not in done.stderr
    assert done.stderr.strip().count("\n") == 0 and "max_speed" in done.stderr
    assert not (tmp_path / "x.onnx").exists()


@pytest.fixture(scope="module")
def walker_gated(tmp_path_factory) -> str:
    """The shipped network behind a gate that leaves the walker in control after a left ankle-pitch failure."""
    gate, rule = _shipped_gate()
    meta = gate_metadata(FaultGate(gate.max_speed, ("left_ankle_pitch",)), rule)
    return _rewrite(tmp_path_factory.mktemp("walker") / "walker.onnx", add=meta)


def test_a_walker_routed_fault_keeps_the_walker_up_where_the_network_at_the_event_falls(files, walker_gated):
    """Left ankle pitch at 0.4 m/s, seed 3: the walker walks on; the network taking over at the failure drops the
    robot. Behind the walker route the gated file and its a = 0 controller are the walker's rollout until the
    detector fires (here: never), i.e. ``--trigger detector``'s; a fault off the route is the gate's as before."""
    plain, _ = files
    specs = benchmark.with_a0_controllers([AlgorithmSpec("baseline"), AlgorithmSpec("ours", plain),
                                   AlgorithmSpec("ours", plain, trigger="detector"),
                                   AlgorithmSpec("routed", walker_gated, kind="learned")])
    assert [s.label for s in specs][-1] == "routed-a0"
    ankle = _rollouts("left_ankle_pitch_0.4mps", "walk-break", specs, n=1)
    assert ankle["ours"]["fell"].all() and not ankle["baseline"]["fell"].any()
    for routed in ("routed", "routed-a0"):
        assert not ankle[routed]["fell"].any() and np.isnan(ankle[routed]["trigger_time"]).all()
        for key in ("contact_force", "motion_energy", "actuation_impulse", "fell"):
            np.testing.assert_array_equal(ankle[routed][key], ankle["ours@det"][key])
            np.testing.assert_array_equal(ankle[routed][key], ankle["baseline"][key])
    knee = _rollouts("left_knee_0.4mps", "walk-break", specs, n=1)  # not on the route: the network at the event
    for key in ("contact_force", "motion_energy", "fell"):
        np.testing.assert_array_equal(knee["routed"][key], knee["ours"][key])
