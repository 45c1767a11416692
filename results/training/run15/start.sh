#!/usr/bin/env bash
# Run 15: run 9's recipe with the hold action (recipe.yml), from run 2's 14.1M widened with the hold action at
# mean 1 (DPC's hold), in logs/ppo/G1Fall-v0_15.
HOLD_MEAN=1 exec "$(dirname "$0")/../fine_tune_shipped.sh" 15 18106272 0
