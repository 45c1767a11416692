# One-off probe. Finding: without the shipped network's arm actions the pelvis and torso take about the crouch's contact force; without its leg actions motion energy rises 0.37-0.52 J; its mean pose held constant beats the scripted controllers on contact force but not ours (results/action_mask/, results/mean_pose/).
"""What a policy learned beyond a pose: copies of an exported policy with its actions masked.

- ``legs0``, ``waist0``, ``arms0``: one joint group's actions held at a = 0 (the group commands the crouch's
  targets, the rest of the body follows the network): which joints carry the result.
- ``meanpose`` (with ``--mean-pose``): every action held at the policy's own mean action after the benchmark's
  pushes (one rollout of every stance-push and walk-push config at ``--seed``): the learned policy reduced to one
  fixed pose, a scripted controller whose pose learning found. Ours − meanpose is what reacting adds to that pose.

The copies are ONNX files with the original's metadata (its actuation, gate and history contract) and one or two
more nodes (``action ← action × mask [+ pose]``); run them beside the original in the benchmark:

    python benchmarks/probes/action_mask.py [--policy FILE.onnx] [--out /tmp/masked] [--mean-pose] [--seed 3]
    g1fall evaluate --scenario stance-push -a ours -a crouch -a legs0=/tmp/masked/legs0.onnx \\
        -a arms0=/tmp/masked/arms0.onnx -a meanpose=/tmp/masked/meanpose.onnx --rollouts 4 --seed 4

The policy sees the masked action as its last action (a_{t−1} in its observation), as it would on a robot whose
group ignored it. Evaluate ``meanpose`` on a seed other than the one its mean was taken at.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import onnx
from onnx import helper, numpy_helper

from g1fall.bench.benchmark import AlgorithmSpec, replay
from g1fall.bench.controllers import LearnedPolicy
from g1fall.bench.scenarios import configs
from g1fall.sim.assets import shipped_policy
from g1fall.sim.robot import JOINT_NAMES, World

GROUPS = {  # joint-name tests: the legs (hips, knees, ankles), the waist, the arms (shoulders, elbows, wrists)
    "legs": lambda name: any(k in name for k in ("hip", "knee", "ankle")),
    "waist": lambda name: name.startswith("waist"),
    "arms": lambda name: any(k in name for k in ("shoulder", "elbow", "wrist")),
}


def _n_actions(model: onnx.ModelProto) -> int:
    (action,) = [o for o in model.graph.output if o.name == "action"]
    return action.type.tensor_type.shape.dim[1].dim_value


def _rewired(model: onnx.ModelProto, mask: np.ndarray, pose: np.ndarray | None = None) -> onnx.ModelProto:
    """A copy of ``model`` whose output ``action`` is the network's action × ``mask`` (+ ``pose``)."""
    out = onnx.ModelProto()
    out.CopyFrom(model)
    graph = out.graph
    for node in graph.node:  # the node that wrote "action" now writes "action_raw"
        node.output[:] = ["action_raw" if o == "action" else o for o in node.output]
    graph.initializer.append(numpy_helper.from_array(mask.astype(np.float32), name="action_mask"))
    if pose is None:
        graph.node.append(helper.make_node("Mul", ["action_raw", "action_mask"], ["action"], name="action_mask_mul"))
    else:
        graph.initializer.append(numpy_helper.from_array(pose.astype(np.float32), name="action_pose"))
        graph.node.append(helper.make_node("Mul", ["action_raw", "action_mask"], ["action_masked"],
                                           name="action_mask_mul"))
        graph.node.append(helper.make_node("Add", ["action_masked", "action_pose"], ["action"], name="action_pose_add"))
    onnx.checker.check_model(out)
    return out


def masked(model: onnx.ModelProto, zeroed: tuple[str, ...]) -> onnx.ModelProto:
    """A copy of ``model`` whose output ``action`` is 0 on the joints of the groups in ``zeroed``."""
    mask = np.ones(_n_actions(model))
    for j, name in enumerate(JOINT_NAMES):
        if any(GROUPS[g](name) for g in zeroed):
            mask[j] = 0.0
    return _rewired(model, mask)


def constant(model: onnx.ModelProto, pose: np.ndarray) -> onnx.ModelProto:
    """A copy of ``model`` whose output ``action`` is ``pose`` whatever its input."""
    return _rewired(model, np.zeros(_n_actions(model)), np.asarray(pose))


def mean_action(policy_file: Path, seed: int) -> np.ndarray:
    """The policy's mean action over every policy step of one rollout of each stance-push and walk-push config at
    ``seed`` (taking over at the push, as the benchmark's oracle trigger does)."""
    policy = LearnedPolicy.from_onnx(policy_file)
    run, actions = policy._run, []

    def recording(history: np.ndarray) -> np.ndarray:
        a = run(history)
        actions.append(np.asarray(a, dtype=np.float64).reshape(-1))
        return a

    policy._run = recording
    spec, world = AlgorithmSpec("ours", policy), World()  # replay takes an in-memory policy as well as a file
    for scenario in ("stance-push", "walk-push"):
        for cfg in configs(scenario):
            replay(cfg, spec, seed, 0, world)
    return np.mean(actions, axis=0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--policy", type=Path, default=None, help="an exported .onnx (default: the shipped policy)")
    ap.add_argument("--out", type=Path, default=Path("/tmp/masked"))
    ap.add_argument("--mean-pose", action="store_true", help="also write meanpose.onnx (about 15 s)")
    ap.add_argument("--seed", type=int, default=3, help="the rollouts the mean pose is taken over")
    args = ap.parse_args()
    args.policy = args.policy or shipped_policy()
    try:  # the policy contract's own checks first: one line naming the file and what is wrong
        LearnedPolicy.from_onnx(args.policy)
    except (OSError, ValueError) as exc:
        print(f"error: --policy {args.policy}: {exc}", file=sys.stderr)
        sys.exit(2)
    model = onnx.load(str(args.policy))
    args.out.mkdir(parents=True, exist_ok=True)
    for group in GROUPS:
        path = args.out / f"{group}0.onnx"
        onnx.save(masked(model, (group,)), str(path))
        kept = [n for n in JOINT_NAMES if not GROUPS[group](n)]
        print(f"{path}: {group} at a = 0, the network drives {len(kept)} joints")
    if args.mean_pose:
        pose = mean_action(args.policy, args.seed)
        path = args.out / "meanpose.onnx"
        onnx.save(constant(model, pose), str(path))
        print(f"{path}: every action at the mean after the pushes of seed {args.seed}: "
              + " ".join(f"{v:+.2f}" for v in pose))


if __name__ == "__main__":
    main()
