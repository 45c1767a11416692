#!/usr/bin/env bash
# The confirm step of a run's selection rule (e.g. run33/selection_rule.md): the shipped file with every default
# algorithm at seeds 5 and 6 (4 rollouts, all 162 configs; the 6 s walk-break window beside them), its targets, then
# the pick added to the same folders with --resume (the same seeded rollouts: only the pick runs) and its targets
# as if it were shipped (as_ours.py):
#   results/training/confirm.sh DIR PICK.onnx NAME      e.g. DIR=results/training/run34/confirm
#   results/training/confirm.sh DIR                     the shipped file's part only (before a pick exists)
#   SEEDS="21 22" results/training/confirm.sh ...       other seeds (default "5 6")
# Folders that already hold the defaults' rollouts are resumed, not rerun. The raw rollouts are not committed.
set -euo pipefail
[ $# -eq 3 ] || [ $# -eq 1 ] || { echo "usage: $0 DIR [PICK.onnx NAME]" >&2; exit 2; }
cd "$(dirname "$0")/../.."
DIR=$1; PICK=${2:-}; NAME=${3:-}; SEEDS=${SEEDS:-5 6}
[ -z "$PICK" ] || [ -f "$PICK" ] || { echo "error: no policy file $PICK" >&2; exit 2; }
copy_seed() {
  cp $DIR/seed$1/summary.json $DIR/summary_seed$1.json
  cp $DIR/seed$1/configs.csv $DIR/configs_seed$1.csv
  cp $DIR/seed$1/run.json $DIR/run_seed$1.json
}
# the shipped file's targets, before any pick joins the folders (targets.py judges "ours" against every algorithm);
# a folder that has them already holds the defaults' rollouts, which the pick's runs below resume
if [ ! -f $DIR/targets_shipped.md ]; then
  for S in $SEEDS; do
    .venv/bin/g1fall evaluate --scenario all --rollouts 4 --seed $S --workers 2 --resume --out $DIR/seed$S \
        -a baseline -a ztc -a dpc -a crouch -a ours -a ours-a0
    .venv/bin/g1fall evaluate --scenario walk-break --window 6 --rollouts 4 --seed $S --workers 2 --resume \
        --out $DIR/walk-break_6s_seed$S -a baseline -a dpc -a ours -a ours-a0
    copy_seed $S
  done
  .venv/bin/python results/targets.py $DIR > $DIR/targets_shipped.md
fi
[ -n "$PICK" ] || { echo "written: $DIR/targets_shipped.md"; exit 0; }
for S in $SEEDS; do
  .venv/bin/g1fall evaluate --scenario all --rollouts 4 --seed $S --workers 2 --resume --out $DIR/seed$S \
      -a baseline -a ztc -a dpc -a crouch -a ours -a ours-a0 -a "$NAME=$PICK"
  copy_seed $S
  # rule 2 counts a DPC "stand" that falls within 6 s as a fall: the same walk-break rollouts recorded for 6 s
  .venv/bin/g1fall evaluate --scenario walk-break --window 6 --rollouts 4 --seed $S --workers 2 --resume \
      --out $DIR/walk-break_6s_seed$S -a baseline -a dpc -a ours -a ours-a0 -a "$NAME=$PICK"
done
.venv/bin/python results/training/as_ours.py $DIR "$NAME" $DIR/$NAME
.venv/bin/python results/targets.py $DIR/$NAME > $DIR/$NAME/targets.md
echo "written: $DIR/targets_shipped.md, $DIR/$NAME/targets.md"
