#!/usr/bin/env bash
# The paper's method, 20M env steps from scratch at training seed 0 (hyperparams/paper.yml says what it is).
# The run writes to logs/paper/ppo/G1Fall-v0_1. To resume on any machine from the committed snapshot:
#   results/paper_method/start.sh resume
set -euo pipefail
cd "$(dirname "$0")/../.."
run=logs/paper/ppo/G1Fall-v0_1
if [ "${1:-}" = resume ]; then
  if [ ! -d "$run" ]; then
    mkdir -p logs/paper/ppo && cp -r results/paper_method/snapshot "$run"
  fi
  exec .venv/bin/g1fall train --resume "$run"
fi
exec .venv/bin/g1fall train --hyperparams hyperparams/paper.yml --seed 0 --log-dir logs/paper
