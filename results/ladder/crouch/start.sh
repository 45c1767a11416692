#!/usr/bin/env bash
# The ladder's crouch rung: the paper's recipe (hyperparams/paper.yml) with the crouch action mapping of ppo.yml
# (actions around a 1.2 crouch, leg PD gains x0.1) and nothing else changed, 20M env steps from scratch at training
# seed 0, as the paper-method run. Writes logs/ladder_crouch/ppo/G1Fall-v0_1. To resume on any machine from the
# committed snapshot (results/ladder/crouch/snapshot, written by results/snapshot.sh RUN SNAP 10000000):
#   results/ladder/crouch/start.sh resume
set -euo pipefail
cd "$(dirname "$0")/../../.."
run=logs/ladder_crouch/ppo/G1Fall-v0_1
if [ "${1:-}" = resume ]; then
  if [ ! -d "$run" ]; then
    mkdir -p logs/ladder_crouch/ppo && cp -r results/ladder/crouch/snapshot "$run"
  fi
  exec .venv/bin/g1fall train --resume "$run"
fi
exec .venv/bin/g1fall train --hyperparams hyperparams/paper.yml -p env.crouch=1.2 -p env.leg_gain_scale=0.1 \
  --seed 0 --log-dir logs/ladder_crouch
