#!/usr/bin/env bash
# Copy what a long run of the paper-method rule needs to go on in a later session into SNAPSHOT_DIR (committed):
# its small files, its latest checkpoint (to resume from) and the candidate leading by selection_rule.md (results/pick.py:
# lowest eval.csv score_vs_scripted at a checkpoint step >= 10M; a tie goes to the later step) as its exported ONNX file,
# which is all that shipping it needs. Run from anywhere: snapshot.sh RUN SNAPSHOT_DIR. It served the paper-method
# run (ended; results/paper_method/decision.md) and serves the ladder's crouch rung, which has the same rule.
set -euo pipefail
cd "$(dirname "$0")/../.."
[ $# -eq 2 ] || { echo "usage: snapshot.sh RUN SNAPSHOT_DIR (the crouch-map run: logs/ladder_crouch/ppo/G1Fall-v0_1 results/ladder/crouch/snapshot)" >&2; exit 2; }
run=$1 snap=$2
[ -d "$run/checkpoints" ] || { echo "snapshot.sh: no checkpoints in '$run'" >&2; exit 2; }
mkdir -p "$(dirname "$snap")"
tmp=$(mktemp -d "$(dirname "$snap")/.snapshot.XXXX")
mkdir -p "$tmp/checkpoints"
for f in config.yml command.txt run.json eval.csv progress.csv best_score.txt; do
  [ -f "$run/$f" ] && cp "$run/$f" "$tmp/"
done
# the command lines as typed (g1fall train ...): lines written before command.txt did so name the venv's path
[ -f "$tmp/command.txt" ] && sed -i 's#^[^ ]*/g1fall #g1fall #' "$tmp/command.txt"
latest=$(ls "$run/checkpoints" | sed -n 's/^model_\([0-9]*\)_steps\.zip$/\1/p' | sort -n | tail -1)
lead=$(.venv/bin/python results/pick.py "$run" --first 10000000 --also "$snap")
cp "$run/checkpoints/model_${latest}_steps.zip" "$tmp/checkpoints/"
# its statistics: the .npz a resumed run writes, the .pkl of the process started before g1fall wrote .npz
for ext in npz pkl; do
  if [ -f "$run/checkpoints/model_vecnormalize_${latest}_steps.$ext" ]; then
    cp "$run/checkpoints/model_vecnormalize_${latest}_steps.$ext" "$tmp/checkpoints/"
  fi
done
if [ -n "$lead" ]; then
  if [ -f "$snap/candidate_${lead}.onnx" ]; then
    cp "$snap/candidate_${lead}.onnx" "$tmp/"
  else
    # --trust-pickle: the run's own statistics pickles (written by the process started before the .npz)
    .venv/bin/g1fall export "$run" --steps "$lead" --trust-pickle --onnx "$tmp/candidate_${lead}.onnx" >/dev/null
  fi
fi
rm -rf "$snap"; mv "$tmp" "$snap"
echo "snapshot: latest $latest, leading candidate ${lead:-none yet} -> $snap"
