#!/usr/bin/env bash
# Run 9: run 8's recipe (recipe.yml, the same file) at training seed 1, in logs/ppo/G1Fall-v0_9: a replicate.
exec "$(dirname "$0")/../fine_tune_shipped.sh" 9 17106272 1
