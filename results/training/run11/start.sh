#!/usr/bin/env bash
# Run 11: run 8's recipe with motion_energy -20 (recipe.yml), from run 2's 14.1M at seed 0, in logs/ppo/G1Fall-v0_11.
exec "$(dirname "$0")/../fine_tune_shipped.sh" 11 17106272
