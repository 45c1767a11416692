#!/usr/bin/env bash
# Run 17: run 16 with the release possible from the event on (recipe.yml), from run 2's 14.1M widened with the hold
# action at mean 1, log-std -0.7 (std 0.5), in logs/ppo/G1Fall-v0_17.
HOLD_MEAN=1 HOLD_LOG_STD=-0.7 exec "$(dirname "$0")/../fine_tune_shipped.sh" 17 16606272 0
