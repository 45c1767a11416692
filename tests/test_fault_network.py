"""A policy file with a second network for actuator faults (``g1fall export --fault-run``): one input, two outputs;
the benchmark runs the push network until an actuator fails and the fault network from then on, whatever the gate's
route; the export refuses what it cannot carry, the loader what it cannot run."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import onnx
import pytest

from g1fall.bench import benchmark
from g1fall.bench.benchmark import AlgorithmSpec
from g1fall.bench.controllers import LearnedPolicy, PolicyError
from g1fall.bench.detector import load_gate
from g1fall.bench.scenarios import find_config
from g1fall.contract import FAULT_OUTPUT
from g1fall.learn.export import export

REPO = Path(__file__).resolve().parents[1]
RUN9, RUN34 = REPO / "results" / "training" / "run9", REPO / "results" / "training" / "run34"
CLI = [sys.executable, "-c", "from g1fall_cli.main import main; main()", "export"]


@pytest.fixture(scope="module")
def files(tmp_path_factory) -> dict[str, Path]:
    """push: run 9's 15.6M (the shipped network), fault: run 34's best model, split: both in one file; each
    behind the shipped gate."""
    folder, gate = tmp_path_factory.mktemp("fault"), load_gate()
    return {"push": export(RUN9, folder / "push.onnx", 15606272, hold_gate=gate),
            "fault": export(RUN34, folder / "fault.onnx", hold_gate=gate),
            "split": export(RUN9, folder / "split.onnx", 15606272, hold_gate=gate, fault=(RUN34, None))}


def test_the_split_file_carries_both_networks_on_one_history(files):
    model = onnx.load(str(files["split"]))
    assert [o.name for o in model.graph.output] == ["action", FAULT_OUTPUT]
    meta = {p.key: p.value for p in model.metadata_props}
    assert meta["fault_output"] == FAULT_OUTPUT and meta["fault_num_timesteps"] == "16250000"
    assert meta["num_timesteps"] == "15606272" and meta["g1fall_version"] == "6"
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


def test_export_refuses_a_bad_fault_run_in_one_line(tmp_path):
    other = tmp_path / "other_run"  # run 34 with another action mapping (crouch 1.0)
    other.mkdir()
    for name in ("best_model.zip", "best_vecnormalize.pkl"):
        (other / name).write_bytes((RUN34 / name).read_bytes())
    (other / "config.yml").write_text((RUN34 / "config.yml").read_text().replace("crouch: 1.2", "crouch: 1.0", 1))
    out = str(tmp_path / "x.onnx")
    for args, words in [
        (("--fault-run", str(tmp_path / "nowhere")), "--fault-run"),
        (("--fault-steps", "100"), "--fault-steps without --fault-run"),
        (("--fault-run", str(RUN34), "--fault-steps", "-5"), "bad --fault-steps -5"),
        (("--fault-run", str(other)), "crouch 1.2 vs 1"),
    ]:
        done = _cli(str(RUN9), "--steps", "15606272", "--onnx", out, *args)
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
