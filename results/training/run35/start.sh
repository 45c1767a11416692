#!/usr/bin/env bash
# Run 35: run 34's recipe (recipe.yml, the same settings) at training seed 2 (run 22's), from run 2's 14.1M to 17.1M,
# in logs/ppo/G1Fall-v0_35: the gate's late takeovers at a second seed.
exec "$(dirname "$0")/../fine_tune_shipped.sh" 35 17106272 2
