"""benchmarks/action_mask.py: a masked copy commands a = 0 on its group and the original's action elsewhere, and
keeps the original's metadata (actuation, gate), so the benchmark runs it as the same policy with one group idle."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import onnx
import onnxruntime as ort

from g1fall.bench.controllers import LearnedPolicy
from g1fall.sim.robot import JOINT_NAMES

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "benchmarks"))
import action_mask  # noqa: E402

SHIPPED = ROOT / "g1fall" / "data" / "ours.onnx"


def test_masked_copy_zeroes_its_group_only_and_keeps_the_metadata(tmp_path):
    model = onnx.load(str(SHIPPED))
    path = tmp_path / "legs0.onnx"
    onnx.save(action_mask.masked(model, ("legs",)), str(path))
    history = np.random.default_rng(0).normal(size=(4, 10, 92)).astype(np.float32)
    original = ort.InferenceSession(str(SHIPPED)).run(None, {"history": history})[0]
    copy = ort.InferenceSession(str(path)).run(None, {"history": history})[0]
    legs = np.array([any(k in n for k in ("hip", "knee", "ankle")) for n in JOINT_NAMES])
    assert legs.sum() == 12
    assert np.all(copy[:, legs] == 0.0) and np.any(original[:, legs] != 0.0)
    np.testing.assert_array_equal(copy[:, ~legs], original[:, ~legs])
    assert {p.key: p.value for p in onnx.load(str(path)).metadata_props} == \
        {p.key: p.value for p in model.metadata_props}
    shipped, masked = LearnedPolicy.from_onnx(SHIPPED), LearnedPolicy.from_onnx(path)
    assert masked.hold_gate == shipped.hold_gate and masked.actuation == shipped.actuation


def test_groups_split_the_joints():
    owners = [[g for g, test in action_mask.GROUPS.items() if test(n)] for n in JOINT_NAMES]
    assert all(len(o) == 1 for o in owners)  # every joint in exactly one group


def test_constant_copy_commands_its_pose_whatever_it_sees(tmp_path):
    model = onnx.load(str(SHIPPED))
    pose = np.linspace(-0.5, 0.5, 29)
    path = tmp_path / "pose.onnx"
    onnx.save(action_mask.constant(model, pose), str(path))
    history = np.random.default_rng(1).normal(size=(3, 10, 92)).astype(np.float32)
    out = ort.InferenceSession(str(path)).run(None, {"history": history})[0]
    np.testing.assert_allclose(out, np.broadcast_to(pose, out.shape), atol=1e-6)
    assert LearnedPolicy.from_onnx(path).hold_gate == LearnedPolicy.from_onnx(SHIPPED).hold_gate
