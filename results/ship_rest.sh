#!/usr/bin/env bash
# After results/ship.sh: the shipped file's other committed checks, rerun for the new file beside the baselines'
# kept rollouts (g1fall evaluate --resume --replace ours: only ours and ours-a0 run; every other algorithm's results
# are the folder's, the same seeded rollouts of unchanged code). About 25 min on 2 cores; a folder without its raw
# results (a fresh clone) runs every algorithm instead, as ship.sh does.
#   results/window/        walk-break over 6 s at the README's seeds 0-2 and at seeds 3-5 (other_seeds/)
#   results/heldout/       every scenario and the 6 s walk-break at held-out seeds 15, 16, and their targets
#   results/paper-size/    98 / 98 / 112 rollouts per config, every default algorithm, and its report figures
# The READMEs of those folders and the README prose around them are reread by hand afterwards.
set -euo pipefail
cd "$(dirname "$0")/.."
g1fall=.venv/bin/g1fall
again() {  # OUT ARGS...: resume OUT with ours replaced, or a fresh run where OUT holds no run yet
    local out=$1; shift
    if [ -f "$out/run.json" ]; then $g1fall evaluate "$@" --out "$out" --resume --replace ours
    else $g1fall evaluate "$@" --out "$out"; fi
}
for seed in 0 1 2; do
    again "results/window/walk-break_6s_seed$seed" --scenario walk-break --window 6 --rollouts 4 --seed "$seed" --workers 1
done
for seed in 3 4 5; do
    again "results/window/other_seeds/walk-break_6s_seed$seed" --scenario walk-break -a baseline -a dpc -a ours \
        -a ours-a0 --window 6 --rollouts 4 --seed "$seed"
done
for seed in 15 16; do
    again "eval/heldout_seed$seed" --scenario all --rollouts 4 --seed "$seed"
    cp "eval/heldout_seed$seed/summary.json" "results/heldout/summary_seed$seed.json"
    cp "eval/heldout_seed$seed/configs.csv" "results/heldout/configs_seed$seed.csv"
    cp "eval/heldout_seed$seed/run.json" "results/heldout/run_seed$seed.json"
    again "results/heldout/walk-break_6s_seed$seed" --scenario walk-break -a baseline -a dpc -a ours -a ours-a0 \
        --window 6 --rollouts 4 --seed "$seed"
done
.venv/bin/python results/targets.py results/heldout > results/heldout/targets.md
again results/paper-size --scenario all --paper-size
$g1fall report results/paper-size
cp results/paper-size/report/{aggregate.png,summary.md,stance-push_by_body.png,walk-push_by_speed.png,walk-break_by_broken.png} \
    results/paper-size/
.venv/bin/python results/targets.py > results/shipped/targets.md  # it reads results/window/ and paper-size/ too
.venv/bin/python results/update_readme.py
echo "done: results/window, results/heldout, results/paper-size; now reread their READMEs and the README prose"
