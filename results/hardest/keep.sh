#!/usr/bin/env bash
# Condition 2 of results/hardest/selection_rule.md: the split file with the pick as its push network (the shipped
# fault network and gate) on the off-grid generalisation grids of the push scenarios (results/generalisation/) at the
# confirm seed, beside every default algorithm.   results/hardest/keep.sh SEED PICK_ONNX
set -euo pipefail
[ $# -eq 2 ] || { echo "usage: $0 SEED PICK_ONNX" >&2; exit 2; }
cd "$(dirname "$0")/../.."
seed=$1 pick=$2 out=logs/hardest/keep$1
common=(--rollouts 4 --seed "$seed" --workers "${WORKERS:-1}" --directions 22.5,112.5,202.5,292.5
        -a baseline -a ztc -a dpc -a crouch -a ours -a ours-a0 -a "pick=$pick")
.venv/bin/g1fall evaluate --scenario stance-push --forces 450,650 "${common[@]}" --out "$out/stance"
.venv/bin/g1fall evaluate --scenario walk-push --forces 600 --speeds 0.3,0.6 "${common[@]}" --out "$out/walkpush"
