#!/usr/bin/env bash
# Copy what one ablation run needs to go on in a later session into results/ablation/snapshot/VARIANT_seedSEED/
# (committed): its small files, its latest checkpoint (start.sh resumes from it) and, as an exported ONNX file, the
# candidate that leads by selection_rule.md so far (the lowest eval.csv score_vs_scripted at a checkpoint step
# >= 2,500,000; a tie goes to the later step): applied step by step the rule picks what it picks at the end, so no
# other checkpoint need be kept. Once a run is done and picked, only its pick stays committed.
#   results/ablation/snapshot.sh full 0
set -euo pipefail
cd "$(dirname "$0")/../.."
variant=${1:-}; seed=${2:-}
run=logs/ablation/$variant/seed$seed/ppo/G1Fall-v0_1
[ $# -eq 2 ] && [ -d "$run/checkpoints" ] || { echo "bad arguments '$*': no checkpoints in '$run'; accepted: VARIANT SEED of a run start.sh began" >&2; exit 2; }
snap=results/ablation/snapshot/${variant}_seed$seed
mkdir -p results/ablation/snapshot
tmp=$(mktemp -d results/ablation/snapshot/.tmp.XXXX)
mkdir -p "$tmp/checkpoints"
for f in config.yml command.txt run.json eval.csv progress.csv best_score.txt; do
  [ -f "$run/$f" ] && cp "$run/$f" "$tmp/"
done
latest=$(ls "$run/checkpoints" | sed -n 's/^model_\([0-9]*\)_steps\.zip$/\1/p' | sort -n | tail -1)
cp "$run/checkpoints/model_${latest}_steps.zip" "$run/checkpoints/model_vecnormalize_${latest}_steps.npz" "$tmp/checkpoints/"
lead=$(.venv/bin/python results/pick.py "$run" --first 2500000 --also "$snap")
if [ -n "$lead" ]; then
  if [ -f "$snap/candidate_${lead}.onnx" ]; then
    cp "$snap/candidate_${lead}.onnx" "$tmp/"
  else
    .venv/bin/g1fall export "$run" --steps "$lead" --onnx "$tmp/candidate_${lead}.onnx" >/dev/null
  fi
fi
rm -rf "$snap"; mv "$tmp" "$snap"
echo "snapshot: latest $latest, leading candidate ${lead:-none yet} -> $snap"
