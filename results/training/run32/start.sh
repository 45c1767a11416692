#!/usr/bin/env bash
# Run 32: run 29 with training pushes U(350, 850) N (recipe.yml), from run 2's 14.1M widened with the
# hold action at mean 0.5, log-std -0.5 (std 0.61: released in the window in half the episodes), at training seed 1,
# in logs/ppo/G1Fall-v0_32.
HOLD_MEAN=0.5 HOLD_LOG_STD=-0.5 exec "$(dirname "$0")/../fine_tune_shipped.sh" 32 17106272 1
