#!/usr/bin/env bash
# Run 37: run 34's recipe with every episode an actuator failure from a walk (recipe.yml), at training seed 1, from
# run 2's 14.1M to 17.1M, in logs/ppo/G1Fall-v0_37: a fault network for the split file (results/fault_network/).
exec "$(dirname "$0")/../fine_tune_shipped.sh" 37 17106272 1
