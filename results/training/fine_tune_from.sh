#!/usr/bin/env bash
# Fine-tune a kept model: SRC's best model (a g1fall train run folder, results/lineage/<run>) as the first checkpoint
# of a new run folder logs/ppo/G1Fall-v0_<N> at SRC_STEPS env steps, then training resumes from it with
# results/training/run<N>/recipe.yml up to TIMESTEPS at training SEED. Go on after a stop with
#   .venv/bin/g1fall train --resume logs/ppo/G1Fall-v0_<N> --hyperparams results/training/run<N>/recipe.yml --timesteps TIMESTEPS
#   results/training/fine_tune_from.sh N SRC SRC_STEPS TIMESTEPS SEED
set -euo pipefail
[ $# -eq 5 ] || { echo "usage: $0 RUN_NUMBER SRC_RUN_DIR SRC_STEPS TIMESTEPS SEED" >&2; exit 2; }
cd "$(dirname "$0")/../.."
n=$1 src=$2 src_steps=$3 timesteps=$4 seed=$5
run=logs/ppo/G1Fall-v0_$n recipe=results/training/run$n/recipe.yml
[ -f "$recipe" ] || { echo "error: no recipe $recipe" >&2; exit 2; }
[ -f "$src/best_model.zip" ] || { echo "error: no best_model.zip in $src" >&2; exit 2; }
[ -e "$run" ] && { echo "error: $run exists; resume it instead (see the header of $0)" >&2; exit 2; }
mkdir -p "$run/checkpoints"
cp "$src/best_model.zip" "$run/checkpoints/model_${src_steps}_steps.zip"
cp "$src/best_vecnormalize.npz" "$run/checkpoints/model_vecnormalize_${src_steps}_steps.npz"
cp "$src/config.yml" "$run/"
# the run trains with run.json's seed, not the one saved in the copied checkpoint (g1fall.learn.train)
echo "{\"seed\": $seed}" > "$run/run.json"
exec .venv/bin/g1fall train --resume "$run" --hyperparams "$recipe" --timesteps "$timesteps"
