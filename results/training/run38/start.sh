#!/usr/bin/env bash
# Run 38: run 37's recipe from run 34's best model (16,250,000 steps, the shipped fault network) to 17,750,000 at
# training seed 1, in logs/ppo/G1Fall-v0_38 (recipe.yml). Go on after a stop with
#   .venv/bin/g1fall train --resume logs/ppo/G1Fall-v0_38 --hyperparams results/training/run38/recipe.yml --timesteps 17750000
exec "$(dirname "$0")/../fine_tune_from.sh" 38 results/lineage/run34 16250000 17750000 1
