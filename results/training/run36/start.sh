#!/usr/bin/env bash
# Run 36: run 34's recipe with late_takeover_prob 0.15 (recipe.yml), at training seed 1 (runs 9 and 34), from run 2's
# 14.1M to 17.1M, in logs/ppo/G1Fall-v0_36.
exec "$(dirname "$0")/../fine_tune_shipped.sh" 36 17106272 1
