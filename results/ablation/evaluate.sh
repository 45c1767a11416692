#!/usr/bin/env bash
# Evaluate the ablation's 12 picks (selection_rule.md, "Evaluation of the picks") once results/ablation/picks.md
# names them all: each pick's ONNX file (its snapshot's candidate, or exported from its run folder) in one g1fall
# evaluate run per seed 0, 1, 2 (all 162 configs, 4 rollouts, DPC and the crouch beside them: every variant on the
# same seeded rollouts), then full and no_lcp at --latency-ms 20,40 and their action smoothness. Copies the
# summaries into results/ablation/eval/ and writes the table (results/ablation/table.py). --resume: a killed
# evaluation goes on.     results/ablation/evaluate.sh       (WORKERS=1 beside a training run)
set -euo pipefail
cd "$(dirname "$0")/../.."
picks=results/ablation/picks.md
[ -f "$picks" ] || { echo "evaluate.sh: $picks not found: results/ablation/picks.py names the picks once all 12 runs are done" >&2; exit 2; }
onnx=logs/ablation/onnx out=results/ablation/eval
mkdir -p "$onnx" "$out"
args=()
while IFS='|' read -r _ variant seed step _; do
  variant=$(echo "$variant" | xargs); seed=$(echo "$seed" | xargs); step=$(echo "$step" | tr -d ', ')
  [[ "$seed" =~ ^[01]$ && "$step" =~ ^[0-9]+$ ]] || continue
  f=$onnx/${variant}_seed$seed.onnx
  if [ ! -f "$f" ]; then
    snap=results/ablation/snapshot/${variant}_seed$seed run=logs/ablation/$variant/seed$seed/ppo/G1Fall-v0_1
    if [ -f "$snap/candidate_$step.onnx" ]; then cp "$snap/candidate_$step.onnx" "$f"
    else .venv/bin/g1fall export "$run" --steps "$step" --onnx "$f"; fi
  fi
  args+=(-a "${variant}_seed$seed=$f")
done < "$picks"
[ ${#args[@]} -eq 12 ] || { echo "evaluate.sh: $picks names ${#args[@]} picks; accepted: 12" >&2; exit 2; }
for s in 0 1 2; do
  dir=logs/ablation/eval/seed$s resume=()
  [ -f "$dir/run.json" ] && resume=(--resume)
  .venv/bin/g1fall evaluate --scenario all --rollouts 4 --seed "$s" --workers "${WORKERS:-0}" "${resume[@]}" \
    --out "$dir" -a dpc -a crouch "${args[@]}"
  cp "$dir/summary.json" "$out/summary_seed$s.json"
done
files=(); lcp=()
for name in full_seed0 full_seed1 no_lcp_seed0 no_lcp_seed1; do files+=("$name=$onnx/$name.onnx"); lcp+=(-a "$name=$onnx/$name.onnx"); done
dir=logs/ablation/eval/latency resume=()
[ -f "$dir/run.json" ] && resume=(--resume)
.venv/bin/g1fall evaluate --scenario all --rollouts 4 --seed 0 --workers "${WORKERS:-0}" "${resume[@]}" \
  --latency-ms 20,40 --out "$dir" -a dpc "${lcp[@]}"
cp "$dir/summary.json" "$out/summary_latency.json"
.venv/bin/python benchmarks/action_smoothness.py "${files[@]}" --scenario all --rollouts 4 --seed 0 \
  | tee "$out/smoothness.txt"
.venv/bin/python results/ablation/table.py
