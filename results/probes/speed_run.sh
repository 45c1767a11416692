#!/usr/bin/env bash
# Probe: trained the runs behind results/training/speed/ (the new training path learns as much per sample as the old).
# Learning per sample, old path against new (issue #12): two seeds each, one run at a time (timings are
# not compared here, only the evaluation-subset curves; each run's own steps/s is in its progress.csv).
# FROZEN=DIR runs the code of another checkout (a git worktree of the commit under test), so that edits
# to this tree while the runs go on cannot change what they measure. TIMESTEPS=N trains N steps instead of the
# files' 500k (the curriculum then reaches p = 1 at N / 2); LOGS=DIR writes the runs there (default logs/speedcmp).
#
#   TIMESTEPS=1000000 LOGS=logs/speedcmp_1m results/probes/speed_run.sh
set -euo pipefail
cd "$(dirname "$0")/../.."
export PYTHONPATH="${FROZEN:-$PWD}"
logs=${LOGS:-logs/speedcmp}
mkdir -p "$logs"
for run in ${RUNS:-new_s1 old_s1 new_s2 old_s2}; do
  path=${run%_s*}; seed=${run#*_s}
  .venv/bin/g1fall train --hyperparams results/training/speed/${path}_path.yml --seed "$seed" \
    ${TIMESTEPS:+--timesteps "$TIMESTEPS"} --log-dir "$logs/$run" > "$logs/$run.log" 2>&1
done
