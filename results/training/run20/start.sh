#!/usr/bin/env bash
# Run 20: run 9's recipe with half the episodes taken over late from DPC's stiff hold (recipe.yml), at training
# seed 1 (run 9's), from run 2's 14.1M to 16.1M (2M steps, the learning rate annealed to 0 over them: a run that
# fits beside its evaluation in one session), in logs/ppo/G1Fall-v0_20.
exec "$(dirname "$0")/../fine_tune_shipped.sh" 20 16106272 1
