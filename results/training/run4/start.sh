#!/usr/bin/env bash
# Run 4: fine-tune the shipped policy (run 2's best model, 14,106,272 steps) with late takeovers
# (recipe.yml: run 2's config with curriculum.late_takeover_prob 0.3) for 4.5M more steps.
#
#   results/training/run4/start.sh           a new run folder logs/ppo/G1Fall-v0_4 from run 2's best model
#   .venv/bin/g1fall train --resume logs/ppo/G1Fall-v0_4 --hyperparams results/training/run4/recipe.yml --timesteps 18606272
#                                            to go on (from the committed snapshot: cp -r results/training/run4 logs/ppo/G1Fall-v0_4)
set -euo pipefail
cd "$(dirname "$0")/../../.."
run=logs/ppo/G1Fall-v0_4
src=results/training/run2
[ -e "$run" ] && { echo "error: $run exists; resume it instead (see the header of $0)" >&2; exit 2; }
mkdir -p "$run/checkpoints"
cp "$src/best_model.zip" "$run/checkpoints/model_14106272_steps.zip"
cp "$src/best_vecnormalize.pkl" "$run/checkpoints/model_vecnormalize_14106272_steps.pkl"
cp "$src/run.json" "$src/config.yml" "$run/"
exec .venv/bin/g1fall train --resume "$run" --hyperparams results/training/run4/recipe.yml --timesteps 18606272
