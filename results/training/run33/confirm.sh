#!/usr/bin/env bash
# Run 33's confirm step (selection_rule.md), the pick's half: the pick beside every default algorithm at seeds 5
# and 6, added with --resume to the folders that already hold the shipped file's rollouts (confirm/seed5, seed6:
# the same seeded rollouts, so only the pick runs), then the targets of both:
#   results/training/run33/confirm.sh results/training/run33/screen/onnx/G1Fall-v0_33_<N>.onnx run33_<N>
# The raw rollouts are not committed: on a fresh machine the first command reruns the defaults as well (~4 min/seed).
set -euo pipefail
cd "$(dirname "$0")/../../.."
PICK=$1; NAME=$2; DIR=results/training/run33/confirm
for S in 5 6; do
  .venv/bin/g1fall evaluate --scenario all --rollouts 4 --seed $S --workers 2 --resume --out $DIR/seed$S \
      -a baseline -a ztc -a dpc -a crouch -a ours -a ours-a0 -a "$NAME=$PICK"
  cp $DIR/seed$S/summary.json $DIR/summary_seed$S.json
  cp $DIR/seed$S/configs.csv $DIR/configs_seed$S.csv
  cp $DIR/seed$S/run.json $DIR/run_seed$S.json
  # rule 2 counts a DPC "stand" that falls within 6 s as a fall: the same walk-break rollouts recorded for 6 s
  .venv/bin/g1fall evaluate --scenario walk-break --window 6 --rollouts 4 --seed $S --workers 2 --resume \
      --out $DIR/walk-break_6s_seed$S -a baseline -a dpc -a ours -a ours-a0 -a "$NAME=$PICK"
done
# targets_shipped.md was written before the pick joined these folders (targets.py judges "ours" against every
# algorithm in the files, and the shipped file is judged against the defaults)
.venv/bin/python results/training/as_ours.py $DIR "$NAME" $DIR/$NAME
.venv/bin/python results/targets.py $DIR/$NAME > $DIR/$NAME/targets.md
echo "written: $DIR/targets_shipped.md, $DIR/$NAME/targets.md"
