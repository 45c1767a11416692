#!/usr/bin/env bash
# Run 23: run 18's recipe (recipe.yml, the same settings) at training seed 2, in logs/ppo/G1Fall-v0_23: a third seed.
exec "$(dirname "$0")/../fine_tune_shipped.sh" 23 17106272 2
