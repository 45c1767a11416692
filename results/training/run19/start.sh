#!/usr/bin/env bash
# Run 19: run 18's recipe with the per-body peak contact-force weight halved (recipe.yml) at training seed 0, from
# run 2's 14.1M, in logs/ppo/G1Fall-v0_19.
exec "$(dirname "$0")/../fine_tune_shipped.sh" 19 17106272 0
