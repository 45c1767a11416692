#!/usr/bin/env bash
# Run 40 (recipe.yml): from run 3's best model (13,000,000 steps, results/lineage/run3) to 15,000,000 at training
# seed 1, in logs/ppo/G1Fall-v0_40 (results/training/fine_tune_from.sh's header says how to go on after a stop).
exec "$(dirname "$0")/../fine_tune_from.sh" 40 results/lineage/run3 13000000 15000000 1
