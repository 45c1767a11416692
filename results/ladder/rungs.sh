#!/usr/bin/env bash
# The ladder from the paper's method to the shipped policy (results/ladder/README.md): each rung one algorithm of
# one g1fall evaluate run per seed, on the same seeded rollouts, all 162 configs, 4 rollouts, seeds 0, 1, 2. A rung
# whose file does not exist yet is left out with one line; rerunning adds it beside the kept ones (--resume).
# Then results/ladder/table.py writes the table from the summaries copied into results/ladder/.
#   results/ladder/rungs.sh            (WORKERS=1 beside a training run)
set -euo pipefail
cd "$(dirname "$0")/../.."
onnx=logs/ladder/onnx
mkdir -p "$onnx"
# rungs 3 and 4 exist as networks already: the shipped push network alone, and with the shipped fault network
# (the lineage of g1fall/data/ours.onnx, results/lineage/README.md: change these with a ship)
push=(results/lineage/run9 --steps 15606272) fault=(--fault-run results/lineage/run34)
[ -f "$onnx/energy.onnx" ] || .venv/bin/g1fall export "${push[@]}" --onnx "$onnx/energy.onnx"
[ -f "$onnx/two-nets.onnx" ] || .venv/bin/g1fall export "${push[@]}" "${fault[@]}" --onnx "$onnx/two-nets.onnx"
args=()
if [ -f g1fall/data/paper.onnx ]; then args+=(-a paper); else echo "rung paper: g1fall/data/paper.onnx does not exist yet; left out" >&2; fi
for rung in crouch-map=results/ladder/crouch/crouch.onnx energy=$onnx/energy.onnx two-nets=$onnx/two-nets.onnx; do
  if [ -f "${rung#*=}" ]; then args+=(-a "$rung"); else echo "rung ${rung%%=*}: ${rung#*=} does not exist yet; left out" >&2; fi
done
args+=(-a ours)
for seed in 0 1 2; do
  out=logs/ladder/seed$seed
  resume=(); [ -f "$out/run.json" ] && resume=(--resume)
  .venv/bin/g1fall evaluate --scenario all --rollouts 4 --seed "$seed" --workers "${WORKERS:-0}" "${resume[@]}" \
    --out "$out" "${args[@]}"
  cp "$out/summary.json" "results/ladder/summary_seed$seed.json"
  cp "$out/configs.csv" "results/ladder/configs_seed$seed.csv"
done
.venv/bin/python results/ladder/table.py
