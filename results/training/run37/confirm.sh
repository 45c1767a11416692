#!/usr/bin/env bash
# The confirm step of run 37's selection_rule.md: walk-break at seeds 23 and 24 (4 rollouts; and the same rollouts
# recorded for 6 s), every default algorithm with the shipped file, then the pick beside them (--resume: only the pick
# runs), then the walk-break table and the fall / share checks.
#   results/training/run37/confirm.sh [PICK_STEPS]     (without it: the default algorithms only)
set -euo pipefail
cd "$(dirname "$0")/../../.."
out=results/training/run37/confirm
pick=()
if [ $# -eq 1 ]; then pick=(-a "run37_$1=logs/fault_network/run37_$1.onnx"); fi
for s in 23 24; do
  .venv/bin/g1fall evaluate --scenario walk-break --rollouts 4 --seed $s --workers 2 --resume --out $out/seed$s \
      -a baseline -a ztc -a dpc -a crouch -a ours -a ours-a0 "${pick[@]}"
  .venv/bin/g1fall evaluate --scenario walk-break --window 6 --rollouts 4 --seed $s --workers 2 --resume \
      --out $out/walk-break_6s_seed$s -a baseline -a dpc -a ours -a ours-a0 "${pick[@]}"
done
.venv/bin/python results/fault_network/walk_break_table.py $out/seed23 $out/seed24 | tee $out/table.md
