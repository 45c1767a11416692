#!/usr/bin/env bash
# Run 33's confirm step (selection_rule.md): the pick beside every default algorithm at seeds 5 and 6, in the
# folders that hold the shipped file's rollouts (results/training/confirm.sh says how):
#   results/training/run33/confirm.sh results/training/run33/screen/onnx/G1Fall-v0_33_<N>.onnx run33_<N>
# (the screened files left the tree: git show 8a3f493:results/training/run33/screen/onnx/G1Fall-v0_33_<N>.onnx)
exec "$(dirname "$0")/../confirm.sh" results/training/run33/confirm "$@"
