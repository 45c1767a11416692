#!/usr/bin/env bash
# Run 26: the shipped recipe with pushes U(350, 850) N at p = 1 (recipe.yml), at training seed 1, from run 2's
# 14.1M, in logs/ppo/G1Fall-v0_26.
exec "$(dirname "$0")/../fine_tune_shipped.sh" 26 17106272 1
