#!/usr/bin/env bash
# Run 34: run 9's recipe with 30 % of the episodes tried as the fault gate's late takeovers (recipe.yml), at training
# seed 1 (run 9's), from run 2's 14.1M to 17.1M (run 9's span), in logs/ppo/G1Fall-v0_34.
exec "$(dirname "$0")/../fine_tune_shipped.sh" 34 17106272 1
