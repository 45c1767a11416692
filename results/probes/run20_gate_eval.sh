#!/usr/bin/env bash
# Probe: wrote results/training/run20/gate/*.md (a takeover from DPC's stiff hold is learnable for contact force, not energy).
# Run 20's candidates behind the stiff hold: for each checkpoint (and the shipped policy), benchmarks/probes/hold_gate.py
# on walk-break (4 rollouts) and both push scenarios (1 rollout) at the selection seeds 3 and 4; one file per
# policy, scenario and seed in results/training/run20/gate/.
#   results/probes/run20_gate_eval.sh [STEPS ...]   # default: the four checkpoints 14.6M-16.1M
set -euo pipefail
cd "$(dirname "$0")/../.."
run=logs/ppo/G1Fall-v0_20 out=results/training/run20/gate
mkdir -p "$out" eval
steps=("${@:-14606272 15106272 15606272 16106272}")
policies=(shipped)
for s in ${steps[*]}; do
    .venv/bin/g1fall export "$run" --steps "$s" --onnx "eval/run20_$s.onnx" > /dev/null
    policies+=("$s")
done
for p in "${policies[@]}"; do
    onnx=$([ "$p" = shipped ] && echo "" || echo "eval/run20_$p.onnx")
    for seed in 3 4; do
        for sc in walk-break stance-push walk-push; do
            f="$out/${p}_${sc}_seed$seed.md"
            [ -s "$f" ] && continue  # done before: the script resumes
            r=$([ "$sc" = walk-break ] && echo 4 || echo 1)
            .venv/bin/python benchmarks/probes/hold_gate.py --scenario "$sc" --seed "$seed" --rollouts "$r" --policy "$onnx" \
                > "$f.part" && mv "$f.part" "$f"
            echo "$p $sc seed $seed: $(tail -n 2 "$f" | tr '\n' ' ')"
        done
    done
done
