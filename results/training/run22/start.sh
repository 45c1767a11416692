#!/usr/bin/env bash
# Run 22: run 9's recipe (recipe.yml, the same settings) at training seed 2, in logs/ppo/G1Fall-v0_22: a third seed.
exec "$(dirname "$0")/../fine_tune_shipped.sh" 22 17106272 2
