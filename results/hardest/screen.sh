#!/usr/bin/env bash
# The hardest-falls screen (results/hardest/selection_rule.md): every candidate push network exported behind the
# shipped gate from commit 8a3f493 (the last that holds their checkpoints) or results/lineage/, then the selection
# set H at the given seed beside Baseline, DPC and the crouch (--resume: a killed screen goes on where it stopped).
#   results/hardest/screen.sh SEED [NAME ...]     (names: a subset of the candidates, e.g. the pick and shipped,
#                                                  or NAME=FILE.onnx for a file exported behind the shipped gate)
set -euo pipefail
[ $# -ge 1 ] || { echo "usage: $0 SEED [CANDIDATE ...]" >&2; exit 2; }
cd "$(dirname "$0")/../.."
seed=$1; shift
declare -A RUN=( [shipped]="lineage/run9 15606272" [r9_17.1M]="run9 17106272" [r22]="run22 14606272"
  [r2]="lineage/run2 best" [r8]="run8 15106272" [r11]="run11 15106272" [r10]="run10 15887168"
  [r18]="run18 16606272" [r21]="run21 17106272" [r23]="run23 14606272" [r24]="run24 16606272"
  [r26]="run26 15606272" [r27]="run27 14606272" [r33]="run33 30000000" [r3]="run3 best" )
ORDER=(shipped r9_17.1M r22 r2 r8 r11 r10 r18 r21 r23 r24 r26 r27 r33 r3)
names=("$@"); [ ${#names[@]} -gt 0 ] || names=("${ORDER[@]}")
src=logs/hardest/src onnx=logs/hardest/onnx out=logs/hardest/seed$seed
mkdir -p "$src" "$onnx"
args=()
for name in "${names[@]}"; do
  if [[ $name == *=* ]]; then
    [ -f "${name#*=}" ] || { echo "candidate file '${name#*=}' not found; accepted: NAME=FILE.onnx" >&2; exit 2; }
    args+=(-a "$name"); continue
  fi
  [ -n "${RUN[$name]:-}" ] || { echo "unknown candidate '$name'; accepted: ${ORDER[*]} or NAME=FILE.onnx" >&2; exit 2; }
  read -r run steps <<< "${RUN[$name]}"
  f=$onnx/$name.onnx
  if [ ! -f "$f" ]; then
    if [[ $run == lineage/* ]]; then dir=results/$run; else
      dir=$src/results/training/$run
      [ -d "$dir" ] || git archive 8a3f493 "results/training/$run" | tar -x -C "$src"
    fi
    step_arg=(); [ "$steps" = best ] || step_arg=(--steps "$steps")
    .venv/bin/g1fall export "$dir" "${step_arg[@]}" --hold-gate hyperparams/hold_gate.yml --trust-pickle --onnx "$onnx/.$name.part.onnx"
    mv "$onnx/.$name.part.onnx" "$f"
  fi
  args+=(-a "$name=$f")
done
run_eval() { .venv/bin/g1fall evaluate --rollouts 4 --seed "$seed" --workers "${WORKERS:-1}" --resume \
  -a baseline -a dpc -a crouch "${args[@]}" "$@"; }
run_eval --scenario stance-push --bodies head --forces 550,650,750 \
  --directions 22.5,67.5,112.5,157.5,202.5,247.5,292.5,337.5 --out "$out/stance_head"
run_eval --scenario stance-push --bodies torso --forces 700,750 \
  --directions 22.5,67.5,112.5,157.5,202.5,247.5,292.5,337.5 --out "$out/stance_torso"
run_eval --scenario walk-push --bodies head,torso --speeds 0.3,0.6 \
  --directions 22.5,67.5,112.5,157.5,202.5,247.5,292.5,337.5 --out "$out/walk"
