#!/usr/bin/env bash
# Run 20: run 9's recipe with half the episodes taken over late from DPC's stiff hold (recipe.yml), at training
# seed 1 (run 9's), from run 2's 14.1M, in logs/ppo/G1Fall-v0_20.
exec "$(dirname "$0")/../fine_tune_shipped.sh" 20 17106272 1
