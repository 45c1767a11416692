#!/usr/bin/env bash
# Run 21: run 18's recipe (recipe.yml) at training seed 1 (run 9's and run 13's), from run 2's 14.1M, in
# logs/ppo/G1Fall-v0_21.
exec "$(dirname "$0")/../fine_tune_shipped.sh" 21 17106272 1
