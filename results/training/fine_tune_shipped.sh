#!/usr/bin/env bash
# Fine-tune run 2's best model (14,106,272 steps in results/lineage/run2; the policy run 9 started from) with results/training/run<N>/recipe.yml:
# a new run folder logs/ppo/G1Fall-v0_<N> holds that model as its checkpoint, then training resumes from it with
# the recipe up to TIMESTEPS (p = 1 throughout: the curriculum already reached it).
#
#   results/training/fine_tune_shipped.sh N TIMESTEPS [SEED]   # SEED: default the shipped run's own (0)
#   .venv/bin/g1fall train --resume logs/ppo/G1Fall-v0_<N> --hyperparams results/training/run<N>/recipe.yml --timesteps TIMESTEPS
set -euo pipefail
[ $# -eq 2 ] || [ $# -eq 3 ] || { echo "usage: $0 RUN_NUMBER TIMESTEPS [SEED]" >&2; exit 2; }
cd "$(dirname "$0")/../.."
n=$1 timesteps=$2
run=logs/ppo/G1Fall-v0_$n recipe=results/training/run$n/recipe.yml src=results/lineage/run2
[ -f "$recipe" ] || { echo "error: no recipe $recipe" >&2; exit 2; }
[ -e "$run" ] && { echo "error: $run exists; resume it instead (see the header of $0)" >&2; exit 2; }
mkdir -p "$run/checkpoints"
# the model and its statistics as the run's first checkpoint (widened when the recipe has the hold action; HOLD_MEAN
# and HOLD_LOG_STD, when set, start the hold action there: seed_checkpoint.py has the defaults)
.venv/bin/python results/training/seed_checkpoint.py "$recipe" "$run" ${HOLD_MEAN:+--hold-mean "$HOLD_MEAN"} \
    ${HOLD_LOG_STD:+--hold-log-std "$HOLD_LOG_STD"}
cp "$src/run.json" "$run/"
[ -e "$run/config.yml" ] || cp "$src/config.yml" "$run/"  # a widened model comes with the recipe's config
# another seed: the run trains with run.json's seed, not the one saved in the copied checkpoint (g1fall.learn.train)
[ $# -eq 3 ] && echo "{\"seed\": $3}" > "$run/run.json"
exec .venv/bin/g1fall train --resume "$run" --hyperparams "$recipe" --timesteps "$timesteps"
