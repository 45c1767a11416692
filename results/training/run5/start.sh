#!/usr/bin/env bash
# Run 5: fine-tune the shipped policy (run 2's best model, 14,106,272 steps) with late takeovers in every episode
# (recipe.yml: run 2's config with curriculum.late_takeover_prob 1.0; run 4 used 0.3) for up to 10M more steps.
#
#   results/training/run5/start.sh           a new run folder logs/ppo/G1Fall-v0_5 from run 2's best model
#   .venv/bin/g1fall train --resume logs/ppo/G1Fall-v0_5 --hyperparams results/training/run5/recipe.yml --timesteps 24106272
#                                            to go on (from the committed snapshot: cp -r results/training/run5 logs/ppo/G1Fall-v0_5)
set -euo pipefail
cd "$(dirname "$0")/../../.."
run=logs/ppo/G1Fall-v0_5
src=results/training/run2
[ -e "$run" ] && { echo "error: $run exists; resume it instead (see the header of $0)" >&2; exit 2; }
mkdir -p "$run/checkpoints"
cp "$src/best_model.zip" "$run/checkpoints/model_14106272_steps.zip"
cp "$src/best_vecnormalize.pkl" "$run/checkpoints/model_vecnormalize_14106272_steps.pkl"
cp "$src/run.json" "$src/config.yml" "$run/"
exec .venv/bin/g1fall train --resume "$run" --hyperparams results/training/run5/recipe.yml --timesteps 24106272
