#!/usr/bin/env bash
# Run 10: run 8's recipe plus the motion_energy_peak penalty (recipe.yml), from the shipped policy's checkpoint, in
# logs/ppo/G1Fall-v0_10. The rate anneals to 0 at 17,106,272 steps as in run 8 (the same schedule step for step).
exec "$(dirname "$0")/../fine_tune_shipped.sh" 10 17106272
