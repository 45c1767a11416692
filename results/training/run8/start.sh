#!/usr/bin/env bash
# Run 8: run 7's annealed fine-tune of the shipped policy with the motion-energy penalty doubled (recipe.yml), in
# logs/ppo/G1Fall-v0_8.
exec "$(dirname "$0")/../fine_tune_shipped.sh" 8 17106272
