#!/usr/bin/env bash
# Run 7: the shipped policy fine-tuned on its own recipe's episodes with the learning rate annealed from 1e-4 to 0
# over 3M steps (recipe.yml), in logs/ppo/G1Fall-v0_7.
exec "$(dirname "$0")/../fine_tune_shipped.sh" 7 17106272
