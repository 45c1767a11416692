"""Which joints carry what a policy learned: copies of an exported policy with one joint group's actions held at
a = 0 (the group commands the crouch's targets, the rest of the body follows the network).

The copies are ONNX files with the original's metadata (its actuation, gate and history contract) and one more
node, ``action ← action × mask``; run them beside the original in the benchmark:

    python benchmarks/action_mask.py [--policy FILE.onnx] [--out /tmp/masked]
    g1fall evaluate --scenario stance-push -a ours -a crouch -a legs0=/tmp/masked/legs0.onnx \\
        -a arms0=/tmp/masked/arms0.onnx --rollouts 4 --seed 3

The policy sees the masked action as its last action (a_{t−1} in its observation), as it would on a robot whose
group ignored it.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import onnx
from onnx import helper, numpy_helper

from g1fall.bench.controllers import LearnedPolicy
from g1fall.sim.assets import shipped_policy
from g1fall.sim.robot import JOINT_NAMES

GROUPS = {  # joint-name tests: the legs (hips, knees, ankles), the waist, the arms (shoulders, elbows, wrists)
    "legs": lambda name: any(k in name for k in ("hip", "knee", "ankle")),
    "waist": lambda name: name.startswith("waist"),
    "arms": lambda name: any(k in name for k in ("shoulder", "elbow", "wrist")),
}


def masked(model: onnx.ModelProto, zeroed: tuple[str, ...]) -> onnx.ModelProto:
    """A copy of ``model`` whose output ``action`` is 0 on the joints of the groups in ``zeroed``."""
    out = onnx.ModelProto()
    out.CopyFrom(model)
    graph = out.graph
    (action,) = [o for o in graph.output if o.name == "action"]
    n = action.type.tensor_type.shape.dim[1].dim_value
    mask = np.ones(n, dtype=np.float32)
    for j, name in enumerate(JOINT_NAMES):
        if any(GROUPS[g](name) for g in zeroed):
            mask[j] = 0.0
    for node in graph.node:  # the node that wrote "action" now writes "action_raw"
        node.output[:] = ["action_raw" if o == "action" else o for o in node.output]
    graph.initializer.append(numpy_helper.from_array(mask, name="action_mask"))
    graph.node.append(helper.make_node("Mul", ["action_raw", "action_mask"], ["action"], name="action_mask_mul"))
    onnx.checker.check_model(out)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--policy", type=Path, default=None, help="an exported .onnx (default: the shipped policy)")
    ap.add_argument("--out", type=Path, default=Path("/tmp/masked"))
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


if __name__ == "__main__":
    main()
