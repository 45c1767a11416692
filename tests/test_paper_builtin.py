"""``paper``, the paper method's policy as a built-in algorithm: a default once g1fall has its file (and its a = 0
controller with it), one line naming the missing file before then, and its own file wherever a run ships or checks
policy files (not ours's, which also says "" for its packaged file)."""

from __future__ import annotations

import hashlib
import json
import shutil

import numpy as np
import onnx
import pytest
from g1fall_cli.main import app
from typer.testing import CliRunner

from g1fall.bench import benchmark
from g1fall.bench.benchmark import AlgorithmSpec, _ship_key, default_algorithms, parse_algorithms, policy_path
from g1fall.sim import assets

runner = CliRunner()
ONE_CONFIG = ["--rollouts", "1", "--directions", "90", "--bodies", "torso", "--forces", "550", "--workers", "1"]


@pytest.fixture
def paper_file(tmp_path, monkeypatch):
    """A stand-in for g1fall/data/paper.onnx: the shipped file with one more metadata entry, so it acts as ours
    does but is another file (another sha256)."""
    model = onnx.load(str(assets.shipped_policy()))
    entry = model.metadata_props.add()
    entry.key, entry.value = "test_stand_in", "paper"
    path = tmp_path / "paper.onnx"
    onnx.save(model, str(path))
    monkeypatch.setattr(assets, "PAPER_POLICY", str(path))  # absolute: it replaces the package's folder
    return path


def test_without_its_file_paper_is_no_default_and_named_missing_in_one_line(tmp_path, monkeypatch):
    monkeypatch.setattr(assets, "PAPER_POLICY", str(tmp_path / "absent.onnx"))
    assert "paper" not in default_algorithms() and "ours" in default_algorithms()
    result = runner.invoke(app, ["evaluate", "-a", "paper", *ONE_CONFIG, "--out", str(tmp_path / "ev")])
    assert result.exit_code == 2, result.output
    lines = result.output.strip().splitlines()
    assert len(lines) == 1 and "paper method's policy is not installed" in lines[0] and "absent.onnx" in lines[0]
    assert not (tmp_path / "ev").exists()


def test_with_its_file_paper_and_its_a0_controller_run_by_default_from_that_file(paper_file, tmp_path):
    assert default_algorithms() == benchmark.ALGORITHMS
    out = tmp_path / "ev"
    result = runner.invoke(app, ["evaluate", *ONE_CONFIG, "--out", str(out)])
    assert result.exit_code == 0, result.output
    summary = json.loads((out / "summary.json").read_text())["stance-push"]
    assert set(summary) == {"baseline", "ztc", "dpc", "crouch", "paper", "paper-a0", "ours", "ours-a0"}
    # the stand-in acts as ours does, on the same seeded rollouts
    for metric in ("contact_force", "motion_energy", "actuation_impulse"):
        assert summary["paper"][metric] == summary["ours"][metric]
    recorded = json.loads((out / "run.json").read_text())["algorithms"]
    digest = hashlib.sha256(paper_file.read_bytes()).hexdigest()
    assert recorded["paper"]["policy_sha256"] == recorded["paper-a0"]["policy_sha256"] == digest
    assert recorded["ours"]["policy_sha256"] != digest
    assert "paper" in summary["ours"]["paired"]  # ours is paired against the paper's method


def test_each_packaged_policy_has_its_own_file_and_ray_key(paper_file):
    specs = {s.name: s for s in benchmark.with_a0_controllers(parse_algorithms(["paper", "ours", "x=" + str(paper_file)]))}
    assert {"paper-a0", "ours-a0"} <= set(specs)
    assert policy_path(specs["paper"]) == policy_path(specs["paper-a0"]) == paper_file
    assert policy_path(specs["ours"]) == policy_path(specs["ours-a0"]) == assets.shipped_policy()
    assert _ship_key(specs["paper"]) == _ship_key(specs["paper-a0"]) != _ship_key(specs["ours"])
    assert _ship_key(specs["x"]) == str(paper_file)
    assert policy_path(AlgorithmSpec("ours", "/some/file.onnx")).name == "file.onnx"


def test_the_packaged_paper_file_is_the_papers_method_at_full_budget():
    """g1fall/data/paper.onnx says in its own metadata that it is the paper's method as stated: Table I's weights
    and no other term (no motion energy), actions around the default pose with the fall-protection PD as they are,
    one network, no gate, from a run of at least 20M env steps, its curriculum at p = 1 (to the rollout)."""
    if not assets.paper_policy_file().is_file():
        pytest.skip("g1fall/data/paper.onnx is not packaged in this checkout")
    import onnxruntime as ort

    from g1fall.learn.rewards import PAPER_WEIGHTS

    meta = ort.InferenceSession(str(assets.paper_policy_file())).get_modelmeta().custom_metadata_map
    weights = json.loads(meta["reward_weights"])
    assert weights.keys() == PAPER_WEIGHTS.keys() and all(weights[k] == pytest.approx(v) for k, v in PAPER_WEIGHTS.items())
    assert "motion_energy" not in weights
    assert float(meta["crouch"]) == 0 and float(meta["leg_gain_scale"]) == 1 and float(meta["leg_gain_max"]) == 0
    assert "fault_output" not in meta and "hold_gate" not in meta  # one network, no gate
    assert int(meta["run_timesteps"]) >= 20_000_000 and int(meta["num_timesteps"]) >= 10_000_000
    assert float(meta["curriculum_p"]) >= 1 - 4096 / 10_000_000  # p of its last rollout: 1 within one rollout
    assert meta["train_command"].startswith("g1fall train --hyperparams hyperparams/paper.yml")


@pytest.fixture
def paper_mapping_file(tmp_path):
    """A policy of the paper's mapping (default pose + a, the fall-protection PD as it is), one network, no gate:
    the shipped file's push network with that mapping written into its metadata."""
    from g1fall.contract import PAPER_MAPPING

    model = onnx.load(str(assets.shipped_policy()))
    kp, kd = PAPER_MAPPING.gains()
    values = {"crouch": "0.0", "leg_gain_scale": "1.0", "kp": json.dumps(kp.tolist()), "kd": json.dumps(kd.tolist()),
              "nominal_pose": json.dumps(PAPER_MAPPING.nominal().tolist())}
    gate_and_fault = {"hold_gate", "hold_release_rule", "hold_target", "hold_kp", "hold_kd"} | {
        p.key for p in model.metadata_props if p.key.startswith("fault_")}
    kept = [(p.key, values.get(p.key, p.value)) for p in model.metadata_props if p.key not in gate_and_fault]
    del model.metadata_props[:]
    for key, value in kept:
        entry = model.metadata_props.add()
        entry.key, entry.value = key, value
    path = tmp_path / "paper_mapping.onnx"
    onnx.save(model, str(path))
    return path


def test_a_policy_of_the_papers_mapping_brings_no_a0_because_its_a0_is_dpc(paper_mapping_file, tmp_path):
    """Its a = 0 controller commands what DPC does, so its rollouts are DPC's bit for bit (a push and an actuator
    failure checked): the defaults leave it out, as the crouch's mapping leaves out the crouch; -a NAME-a0 still
    runs it."""
    specs = benchmark.with_a0_controllers(parse_algorithms(["dpc", f"p={paper_mapping_file}"]))
    assert [s.name for s in specs] == ["dpc", "p"]
    out = tmp_path / "ev"
    for scenario in (["--scenario", "stance-push", *ONE_CONFIG],
                     ["--scenario", "walk-break", "--speeds", "0.3", "--broken", "right_knee", "--rollouts", "1",
                      "--workers", "1"]):
        result = runner.invoke(app, ["evaluate", *scenario, "-a", "dpc", "-a", f"p={paper_mapping_file}", "-a", "p-a0",
                                     "--out", str(out), "--seed", "7"])
        assert result.exit_code == 0, result.output
        (config,) = [d for d in (out / "raw").glob("*/*") if d.is_dir()]
        dpc, a0 = np.load(config / "dpc.npz"), np.load(config / "p-a0.npz")
        assert dpc.files == a0.files and all(np.array_equal(dpc[k], a0[k], equal_nan=True) for k in dpc.files)
        shutil.rmtree(out)
