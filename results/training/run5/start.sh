#!/usr/bin/env bash
# Run 5: the shipped policy fine-tuned with late takeovers in every episode (recipe.yml: run 2's config with
# curriculum.late_takeover_prob 1.0; run 4 used 0.3) for up to 10M more steps, in logs/ppo/G1Fall-v0_5.
exec "$(dirname "$0")/../fine_tune_shipped.sh" 5 24106272
