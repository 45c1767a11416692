#!/usr/bin/env bash
# The screen of run 38's selection_rule.md (results/fault_network/screen.sh): the checkpoints given, or those the rule
# names (the last step is given by hand).   results/training/run38/screen.sh [STEPS ...]
set -euo pipefail
steps=("$@")
[ ${#steps[@]} -gt 0 ] || steps=(16500000 17000000 17500000)
exec "$(dirname "$0")/../../fault_network/screen.sh" 38 "${steps[@]}"
