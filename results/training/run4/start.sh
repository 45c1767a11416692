#!/usr/bin/env bash
# Run 4: the shipped policy fine-tuned with late takeovers (recipe.yml: run 2's config with
# curriculum.late_takeover_prob 0.3) for 4.5M more steps, in logs/ppo/G1Fall-v0_4.
exec "$(dirname "$0")/../fine_tune_shipped.sh" 4 18606272
