#!/usr/bin/env bash
# Run 14: run 9's recipe with the stiffness action (recipe.yml), from run 2's 14.1M widened, in logs/ppo/G1Fall-v0_14.
exec "$(dirname "$0")/../fine_tune_shipped.sh" 14 19606272 0
