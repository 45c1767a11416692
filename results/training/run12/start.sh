#!/usr/bin/env bash
# Run 12: run 8's recipe with env.ankle_contact_weight 1 (recipe.yml), from run 2's 14.1M at seed 0, in
# logs/ppo/G1Fall-v0_12.
exec "$(dirname "$0")/../fine_tune_shipped.sh" 12 17106272
