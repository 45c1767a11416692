#!/usr/bin/env bash
# Run 39 (recipe.yml): from run 3's best model (13,000,000 steps, results/lineage/run3) to 15,000,000 at training
# seed 1, in logs/ppo/G1Fall-v0_39. Go on after a stop with
#   .venv/bin/g1fall train --resume logs/ppo/G1Fall-v0_39 --hyperparams results/training/run39/recipe.yml --timesteps 15000000
set -euo pipefail
cd "$(dirname "$0")/../../.."
run=logs/ppo/G1Fall-v0_39 src=results/lineage/run3
[ -e "$run" ] && { echo "error: $run exists; resume it instead (see the header of $0)" >&2; exit 2; }
mkdir -p "$run/checkpoints"
cp "$src/best_model.zip" "$run/checkpoints/model_13000000_steps.zip"
cp "$src/best_vecnormalize.npz" "$run/checkpoints/model_vecnormalize_13000000_steps.npz"
cp "$src/config.yml" "$run/"
echo '{"seed": 1}' > "$run/run.json"
exec .venv/bin/g1fall train --resume "$run" --hyperparams results/training/run39/recipe.yml --timesteps 15000000
