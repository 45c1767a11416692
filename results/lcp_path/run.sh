#!/usr/bin/env bash
# LCP on the deployed path, before and after, on one checkpoint lineage: the shipped push network (run 9 at
# 15,606,272, results/lineage/run9) fine-tuned +STEPS env steps with its own recipe at a constant learning rate,
# once with lcp.path acting (the penalty on the path each rollout acted with) and once with lcp.path deployed
# (history -> phi -> actor on every rollout). Then, for both and for the start checkpoint, the LCP quantity and
# action Jacobians on each path (benchmarks/lcp_paths.py) and mean |a_t - a_(t-1)| on the benchmark
# (benchmarks/action_smoothness.py, seed 3, 1 rollout). Writes to logs/lcp/ and results/lcp_path/measured.md.
set -euo pipefail
cd "$(dirname "$0")/../.."
steps=${STEPS:-300000}
start=15606272
end=$((start + steps))
py=.venv/bin/python
# the last checkpoint of a run folder: training rounds --timesteps up to whole rollouts (16 x 256)
last() { ls "$1/checkpoints" 2>/dev/null | sed -n 's/^model_\([0-9]*\)_steps\.zip$/\1/p' | sort -n | tail -1; }
for v in acting deployed; do
  d=logs/lcp/ppo/G1Fall-v0_$v
  have=$(last "$d" || true)
  if [ -z "$have" ] || [ "$have" -lt "$end" ]; then
    rm -rf "$d"; mkdir -p "$d/checkpoints"
    cp results/lineage/run9/checkpoints/model_vecnormalize_${start}_steps.npz results/lineage/run9/checkpoints/model_${start}_steps.zip "$d/checkpoints/"
    cp results/lineage/run9/{config.yml,command.txt,run.json} "$d/"
    sed "s/^    subsample: .*/&\n    path: $v/" results/lineage/run9/config.yml > "$d/config.yml"
    sed -e "s/^    subsample: .*/&\n    path: $v/" -e '/^    lr_final:/d' -e '/^    lr_anneal_start:/d' \
        -e 's/^    eval_every: .*/    eval_every: 0/' -e 's/^    checkpoint_every: .*/    checkpoint_every: 100000/' \
        results/lineage/run9/config.yml > "logs/lcp/recipe_$v.yml"
    .venv/bin/g1fall train --resume "$d" --hyperparams "logs/lcp/recipe_$v.yml" --timesteps "$end"
  fi
  .venv/bin/g1fall export "$d" --steps "$(last "$d")" --onnx "logs/lcp/$v.onnx"
done
.venv/bin/g1fall export logs/lcp/ppo/G1Fall-v0_acting --steps "$start" --onnx logs/lcp/start.onnx
{
  echo "# LCP path: run 9's 15,606,272 fine-tuned +$steps steps with lcp.path acting / deployed"
  echo
  for v in acting deployed; do
    echo "## lcp_paths.py, $v fine-tune"; echo
    $py benchmarks/lcp_paths.py logs/lcp/ppo/G1Fall-v0_$v --steps "$(last logs/lcp/ppo/G1Fall-v0_$v)"; echo
  done
  echo "## lcp_paths.py, start checkpoint"; echo
  $py benchmarks/lcp_paths.py logs/lcp/ppo/G1Fall-v0_acting --steps "$start"; echo
  echo "## action smoothness"; echo
  $py benchmarks/action_smoothness.py start=logs/lcp/start.onnx acting=logs/lcp/acting.onnx deployed=logs/lcp/deployed.onnx
} > results/lcp_path/measured.md
cat results/lcp_path/measured.md
