#!/usr/bin/env bash
# Run 18: run 8's recipe plus the per-body peak contact-force penalty (recipe.yml) at training seed 0, from run 2's
# 14.1M, in logs/ppo/G1Fall-v0_18.
exec "$(dirname "$0")/../fine_tune_shipped.sh" 18 17106272 0
