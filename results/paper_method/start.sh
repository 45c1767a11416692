#!/usr/bin/env bash
# The paper's method, 20M env steps from scratch at training seed 0 (hyperparams/paper.yml says what it is), into
# logs/paper/ppo/G1Fall-v0_1. The run that g1fall/data/paper.onnx comes from ran this command across four sessions,
# resumed from committed snapshots (decision.md); it ended at 20,000,512 steps and its pick's checkpoint is kept in
# results/lineage/paper/. Ctrl-C saves a checkpoint; `results/paper_method/start.sh resume` goes on from it.
set -euo pipefail
cd "$(dirname "$0")/../.."
run=logs/paper/ppo/G1Fall-v0_1
if [ "${1:-}" = resume ]; then
  exec .venv/bin/g1fall train --resume "$run"
fi
exec .venv/bin/g1fall train --hyperparams hyperparams/paper.yml --seed 0 --log-dir logs/paper
