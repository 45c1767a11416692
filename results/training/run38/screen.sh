#!/usr/bin/env bash
# The screen of run 38's selection_rule.md: every checkpoint given (default: those the rule names that exist; the last step is given by hand) exported
# as the split file's fault network, walk-break at seeds 3 and 4 beside the shipped file (--resume: a folder keeps the
# rollouts already run, so the screen can follow the run), then the table.
#   results/training/run38/screen.sh [STEPS ...]
set -euo pipefail
cd "$(dirname "$0")/../../.."
run=logs/ppo/G1Fall-v0_38
steps=("$@")
[ ${#steps[@]} -gt 0 ] || steps=(16500000 17000000 17500000)
args=()
mkdir -p logs/fault_network
for c in "${steps[@]}"; do
  [ -f "$run/checkpoints/model_${c}_steps.zip" ] || continue
  f=logs/fault_network/run38_$c.onnx
  [ -f "$f" ] || .venv/bin/g1fall export results/training/run9 --steps 15606272 --fault-run "$run" --fault-steps "$c" \
      --hold-gate hyperparams/hold_gate.yml --onnx "$f"
  args+=(-a "run38_$c=$f")
done
for s in 3 4; do
  .venv/bin/g1fall evaluate --scenario walk-break --rollouts 4 --seed $s --workers 2 --resume \
      --out results/training/run38/screen/seed$s -a baseline -a ztc -a dpc -a crouch -a ours -a ours-a0 "${args[@]}"
done
.venv/bin/python results/fault_network/walk_break_table.py results/training/run38/screen/seed3 \
    results/training/run38/screen/seed4 | tee results/training/run38/screen/selection.md
