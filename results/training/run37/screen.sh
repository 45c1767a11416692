#!/usr/bin/env bash
# The screen of run 37's selection_rule.md (results/fault_network/screen.sh): the checkpoints given, or those the rule
# names.   results/training/run37/screen.sh [STEPS ...]
set -euo pipefail
steps=("$@")
[ ${#steps[@]} -gt 0 ] || steps=(14500000 15000000 15500000 16000000 16500000 17000000 17106272)
exec "$(dirname "$0")/../../fault_network/screen.sh" 37 "${steps[@]}"
