#!/usr/bin/env bash
# Does the paper's method work? g1fall/data/paper.onnx beside Baseline, ZTC, DPC (its a = 0 controller: DPC itself)
# and the crouch on all 162 configs, 4 rollouts, at the README's seeds 0, 1, 2 (run only after decision.md named the
# pick). Runs into logs/paper_bench/seed<S>/, copies each seed's summary.json and configs.csv into
# results/paper_method/benchmark/ and writes results/paper_method/claim.md (claim.py). The same seeded rollouts as
# every other g1fall evaluate run at these seeds: a regenerated results/shipped/ repeats these algorithms' numbers.
#   results/paper_method/benchmark.sh          (WORKERS=1 beside a training run)
set -euo pipefail
cd "$(dirname "$0")/../.."
[ -f g1fall/data/paper.onnx ] || { echo "benchmark.sh: g1fall/data/paper.onnx does not exist yet" >&2; exit 2; }
dest=results/paper_method/benchmark
mkdir -p "$dest"
for seed in 0 1 2; do
  out=logs/paper_bench/seed$seed
  resume=(); [ -f "$out/run.json" ] && resume=(--resume)
  .venv/bin/g1fall evaluate --scenario all --rollouts 4 --seed "$seed" --workers "${WORKERS:-0}" "${resume[@]}" \
    --out "$out" -a baseline -a ztc -a dpc -a crouch -a paper
  cp "$out/summary.json" "$dest/summary_seed$seed.json"
  cp "$out/configs.csv" "$dest/configs_seed$seed.csv"
  cp "$out/run.json" "$dest/run_seed$seed.json"
done
.venv/bin/python results/paper_method/claim.py "$dest"/summary_seed{0,1,2}.json > results/paper_method/claim.md
cat results/paper_method/claim.md
