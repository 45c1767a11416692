#!/usr/bin/env bash
# Run 6: run 5 with VecNormalize's statistics frozen (recipe.yml: train.freeze_normalization true), in
# logs/ppo/G1Fall-v0_6, for up to 10M more steps.
exec "$(dirname "$0")/../fine_tune_shipped.sh" 6 24106272
