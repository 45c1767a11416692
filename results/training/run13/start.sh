#!/usr/bin/env bash
# Run 13: run 11's recipe (recipe.yml, the same settings) at training seed 1, in logs/ppo/G1Fall-v0_13: a replicate.
exec "$(dirname "$0")/../fine_tune_shipped.sh" 13 17106272 1
