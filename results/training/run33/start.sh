#!/usr/bin/env bash
# Run 33: the shipped recipe from scratch, 30M env steps, training seed 3 (recipe.yml says why). Resume, on any
# machine, from this folder as commit 8a3f493 holds it (with its 30M checkpoint; docs/experiments.md):
#   mkdir -p logs/ppo/G1Fall-v0_33 && git archive 8a3f493 results/training/run33 | tar -x --strip-components=3 -C logs/ppo/G1Fall-v0_33
#   .venv/bin/g1fall train --resume logs/ppo/G1Fall-v0_33
set -euo pipefail
cd "$(dirname "$0")/../../.."
exec .venv/bin/g1fall train --hyperparams results/training/run33/recipe.yml --seed 3 --log-dir "${LOG_DIR:-logs}"
