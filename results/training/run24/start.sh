#!/usr/bin/env bash
# Run 24: run 21's recipe with the contact-force peak term off in actuator-failure episodes (recipe.yml), at training
# seed 1, from run 2's 14.1M, in logs/ppo/G1Fall-v0_24.
exec "$(dirname "$0")/../fine_tune_shipped.sh" 24 17106272 1
