#!/usr/bin/env bash
# The walk-break screen of a fault-network run (results/training/run37/selection_rule.md, run38's): each checkpoint
# given, if the run has it, exported as the split file's fault network (run 9's 15.6M for pushes, the shipped gate),
# walk-break at seeds 3 and 4 beside the shipped file (--resume: a folder keeps the rollouts already run, so the
# screen can follow the run), then the table into results/training/run<N>/screen/selection.md.
#   results/fault_network/screen.sh N STEPS [STEPS ...]
set -euo pipefail
[ $# -ge 2 ] || { echo "usage: $0 RUN_NUMBER STEPS [STEPS ...]" >&2; exit 2; }
cd "$(dirname "$0")/../.."
n=$1; shift
run=logs/ppo/G1Fall-v0_$n screen=results/training/run$n/screen
args=()
mkdir -p logs/fault_network
for c in "$@"; do
  [ -f "$run/checkpoints/model_${c}_steps.zip" ] || continue
  f=logs/fault_network/run${n}_$c.onnx
  [ -f "$f" ] || .venv/bin/g1fall export results/lineage/run9 --steps 15606272 --fault-run "$run" --fault-steps "$c" \
      --hold-gate hyperparams/hold_gate.yml --onnx "$f"
  args+=(-a "run${n}_$c=$f")
done
for s in 3 4; do
  .venv/bin/g1fall evaluate --scenario walk-break --rollouts 4 --seed $s --workers 2 --resume \
      --out $screen/seed$s -a baseline -a ztc -a dpc -a crouch -a ours -a ours-a0 "${args[@]}"
done
.venv/bin/python results/fault_network/walk_break_table.py $screen/seed3 $screen/seed4 | tee $screen/selection.md
