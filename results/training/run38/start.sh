#!/usr/bin/env bash
# Run 38: run 37's recipe from run 34's best model (16,250,000 steps, the shipped fault network) to 17,750,000 at
# training seed 1, in logs/ppo/G1Fall-v0_38 (recipe.yml). Go on after a stop with
#   .venv/bin/g1fall train --resume logs/ppo/G1Fall-v0_38 --hyperparams results/training/run38/recipe.yml --timesteps 17750000
set -euo pipefail
cd "$(dirname "$0")/../../.."
run=logs/ppo/G1Fall-v0_38 src=results/lineage/run34
[ -e "$run" ] && { echo "error: $run exists; resume it instead (see the header of $0)" >&2; exit 2; }
mkdir -p "$run/checkpoints"
cp "$src/best_model.zip" "$run/checkpoints/model_16250000_steps.zip"
cp "$src/best_vecnormalize.npz" "$run/checkpoints/model_vecnormalize_16250000_steps.npz"
cp "$src/config.yml" "$src/run.json" "$run/"
exec .venv/bin/g1fall train --resume "$run" --hyperparams results/training/run38/recipe.yml --timesteps 17750000
