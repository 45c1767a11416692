#!/usr/bin/env bash
# Copy what a long run needs to go on in a later session into SNAPSHOT_DIR (committed): its small files, its latest
# checkpoint (to resume from) and, as an exported ONNX file, the candidate that leads by its rule so far
# (results/pick.py: the lowest eval.csv score_vs_scripted at a checkpoint step >= FIRST; a tie goes to the later
# step). Applied step by step the rule picks what it picks at the end, so no other checkpoint need be kept.
#   results/snapshot.sh RUN SNAPSHOT_DIR FIRST
# The ladder's crouch rung: results/snapshot.sh logs/ladder_crouch/ppo/G1Fall-v0_1 results/ladder/crouch/snapshot 10000000
# An ablation run: results/ablation/snapshot.sh VARIANT SEED.
set -euo pipefail
cd "$(dirname "$0")/.."
[ $# -eq 3 ] || { echo "usage: results/snapshot.sh RUN SNAPSHOT_DIR FIRST (got '$*')" >&2; exit 2; }
run=$1 snap=$2 first=$3
[ -d "$run/checkpoints" ] || { echo "snapshot.sh: no checkpoints in '$run'; accepted: a g1fall train run folder" >&2; exit 2; }
mkdir -p "$(dirname "$snap")"
tmp=$(mktemp -d "$(dirname "$snap")/.snapshot.XXXX")
mkdir -p "$tmp/checkpoints"
for f in config.yml command.txt run.json eval.csv progress.csv best_score.txt; do
  [ -f "$run/$f" ] && cp "$run/$f" "$tmp/"
done
# the command lines as typed (g1fall train ...): lines written before command.txt did so name the venv's path
[ -f "$tmp/command.txt" ] && sed -i 's#^[^ ]*/g1fall #g1fall #' "$tmp/command.txt"
latest=$(ls "$run/checkpoints" | sed -n 's/^model_\([0-9]*\)_steps\.zip$/\1/p' | sort -n | tail -1)
cp "$run/checkpoints/model_${latest}_steps.zip" "$run/checkpoints/model_vecnormalize_${latest}_steps.npz" "$tmp/checkpoints/"
lead=$(.venv/bin/python results/pick.py "$run" --first "$first" --also "$snap")
if [ -n "$lead" ]; then
  if [ -f "$snap/candidate_${lead}.onnx" ]; then
    cp "$snap/candidate_${lead}.onnx" "$tmp/"
  else
    .venv/bin/g1fall export "$run" --steps "$lead" --onnx "$tmp/candidate_${lead}.onnx" >/dev/null
  fi
fi
rm -rf "$snap"; mv "$tmp" "$snap"
echo "snapshot: latest $latest, leading candidate ${lead:-none yet} -> $snap"
