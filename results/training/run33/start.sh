#!/usr/bin/env bash
# Run 33: the shipped recipe from scratch, 30M env steps, training seed 3 (recipe.yml says why). Resume, on any
# machine, from the committed snapshot of this folder:
#   mkdir -p logs/ppo && cp -r results/training/run33 logs/ppo/G1Fall-v0_33
#   .venv/bin/g1fall train --resume logs/ppo/G1Fall-v0_33
set -euo pipefail
cd "$(dirname "$0")/../../.."
exec .venv/bin/g1fall train --hyperparams results/training/run33/recipe.yml --seed 3 --log-dir "${LOG_DIR:-logs}"
