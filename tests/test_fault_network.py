"""A policy file with a second network for actuator faults (``g1fall export --fault-run``): one input, two outputs;
the benchmark runs the push network until an actuator fails and the fault network from then on, whatever the gate's
route; the export refuses what it cannot carry, the loader what it cannot run. The two networks are two tiny trained
runs of the shipped action mapping (``tiny_runs``), exported behind the shipped gate as the shipped file is."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import onnx
import pytest
import yaml

from g1fall.bench import benchmark
from g1fall.bench.benchmark import AlgorithmSpec
from g1fall.bench.controllers import LearnedPolicy, PolicyError
from g1fall.bench.detector import load_gate
from g1fall.bench.scenarios import find_config
from g1fall.contract import FAULT_OUTPUT
from g1fall.learn.export import export

REPO = Path(__file__).resolve().parents[1]
CLI = [sys.executable, "-c", "from g1fall_cli.main import main; main()", "export"]
PUSH_STEPS = 256  # a checkpoint of the push run, chosen by --steps as the shipped push network is


@pytest.fixture(scope="module")
def files(tiny_runs, tmp_path_factory) -> dict[str, Path]:
    """push: the push run's 256-step checkpoint, fault: the fault run's trained model, split: both in one file;
    each behind the shipped gate."""
    folder, gate = tmp_path_factory.mktemp("fault"), load_gate()
    push_run, fault_run = tiny_runs["push"], tiny_runs["fault"]
    return {"push": export(push_run, folder / "push.onnx", PUSH_STEPS, hold_gate=gate),
            "fault": export(fault_run, folder / "fault.onnx", hold_gate=gate),
            "split": export(push_run, folder / "split.onnx", PUSH_STEPS, hold_gate=gate, fault=(fault_run, None))}


def _meta(path: Path) -> dict[str, str]:
    return {p.key: p.value for p in onnx.load(str(path)).metadata_props}


def test_the_split_file_carries_both_networks_on_one_history(files):
    model = onnx.load(str(files["split"]))
    assert [o.name for o in model.graph.output] == ["action", FAULT_OUTPUT]
    meta, fault_meta = _meta(files["split"]), _meta(files["fault"])
    assert meta["fault_output"] == FAULT_OUTPUT and meta["fault_num_timesteps"] == fault_meta["num_timesteps"] == "768"
    assert meta["num_timesteps"] == _meta(files["push"])["num_timesteps"] == str(PUSH_STEPS)
    assert meta["g1fall_version"] == "6" and meta["fault_train_command"] == fault_meta["train_command"]
    split, push, fault = (LearnedPolicy.from_onnx(files[k]) for k in ("split", "push", "fault"))
    assert split.has_fault_network and not push.has_fault_network and split.hold_gate == push.hold_gate
    history = np.random.default_rng(0).normal(size=(1, 10, 92)).astype(np.float32)
    np.testing.assert_array_equal(split._run(history), push._run(history))
    np.testing.assert_array_equal(split._run_fault(history), fault._run(history))
    assert not np.array_equal(push._run(history), fault._run(history))  # two different networks


def _run(cfg_id: str, scenario: str, files: dict[str, Path]) -> dict[str, dict[str, np.ndarray]]:
    specs = [AlgorithmSpec(name, str(files[name]), kind="learned") for name in ("push", "fault", "split")]
    return benchmark.run_config(find_config(scenario, cfg_id), specs, 1, seed=3)


@pytest.mark.parametrize("cfg_id,scenario,acts", [
    ("750N_90deg_torso", "stance-push", "push"),           # a push: the push network
    ("left_knee_0.4mps", "walk-break", "fault"),          # the gate's network route: the fault network at the event
    ("left_knee_0.15mps", "walk-break", "fault"),        # the hold route: the fault network after the release
])
def test_the_split_file_runs_the_fault_network_once_an_actuator_has_failed(files, cfg_id, scenario, acts):
    out = _run(cfg_id, scenario, files)
    other = "push" if acts == "fault" else "fault"
    for key in ("contact_force", "motion_energy", "actuation_impulse", "fell"):
        np.testing.assert_array_equal(out["split"][key], out[acts][key])
    assert not np.array_equal(out["split"]["motion_energy"], out[other]["motion_energy"])


def _cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([*CLI, *args], cwd=REPO, capture_output=True, text=True)


def test_export_refuses_a_bad_fault_run_in_one_line(tiny_runs, tmp_path):
    push_run, fault_run = tiny_runs["push"], tiny_runs["fault"]
    other = tmp_path / "other_run"  # the fault run with another action mapping (crouch 1.0)
    other.mkdir()
    for name in ("final_model.zip", "vecnormalize.npz"):
        (other / name).write_bytes((fault_run / name).read_bytes())
    cfg = yaml.safe_load((fault_run / "config.yml").read_text())
    assert cfg["G1Fall-v0"]["env"]["crouch"] == 1.2
    cfg["G1Fall-v0"]["env"]["crouch"] = 1.0
    (other / "config.yml").write_text(yaml.safe_dump(cfg, sort_keys=False))
    out = str(tmp_path / "x.onnx")
    for args, words in [
        (("--fault-run", str(tmp_path / "nowhere")), "--fault-run"),
        (("--fault-steps", "100"), "--fault-steps without --fault-run"),
        (("--fault-run", str(fault_run), "--fault-steps", "-5"), "bad --fault-steps -5"),
        (("--fault-run", str(other)), "crouch 1.2 vs 1"),
    ]:
        done = _cli(str(push_run), "--steps", str(PUSH_STEPS), "--onnx", out, *args)
        assert done.returncode == 2 and "Traceback" not in done.stderr, done.stderr
        assert done.stderr.strip().count("\n") == 0 and words in done.stderr, done.stderr
    assert not Path(out).exists()


def test_a_file_that_names_a_missing_fault_output_is_refused(files, tmp_path):
    model = onnx.load(str(files["push"]))  # one output only
    entry = model.metadata_props.add()
    entry.key, entry.value = "fault_output", FAULT_OUTPUT
    bad = tmp_path / "bad.onnx"
    onnx.save(model, str(bad))
    with pytest.raises(PolicyError, match="fault_output 'action_fault' but returns"):
        LearnedPolicy.from_onnx(bad)
