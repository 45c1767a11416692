#!/usr/bin/env bash
# Ship a policy: export it into the package, then regenerate every committed result that depends on the shipped
# policy and the README sections generated from them. About 25 min on 2 cores.
#
#   results/ship.sh RUN_DIR STEPS      e.g. results/ship.sh logs/ppo/G1Fall-v0_2 12606272
#   results/ship.sh RUN_DIR best       the run's best_model.zip
#   GATE=none results/ship.sh ...      without the fault hold gate (default: hyperparams/hold_gate.yml; a run with
#                                      its own hold action, env.leg_gain_max > 0, needs GATE=none)
#   FAULT_RUN=DIR [FAULT_STEPS=N] results/ship.sh ...   with DIR's network (its best model, or its checkpoint at
#                                      N) as the fault network: it acts once an actuator has failed
#   FAULT_RUN=results/lineage/run34 results/ship.sh results/lineage/run9 15606272
#                                      the shipped file (results/lineage/ holds the checkpoints it is made from)
#
# Choose RUN_DIR/STEPS first with benchmarks/select_checkpoints.py (held-out seeds 3 and 4, never 0-2). The
# README prose outside the generated sections (robustness findings, detector and deployment figures, the
# run's story) still has to be reread against the new files.
set -euo pipefail
cd "$(dirname "$0")/.."
run=${1:?usage: results/ship.sh RUN_DIR STEPS}
steps=${2:?usage: results/ship.sh RUN_DIR STEPS}
g1fall=.venv/bin/g1fall
gate=${GATE:-hyperparams/hold_gate.yml}
gate_args=()
[ "$gate" = none ] || gate_args=(--hold-gate "$gate")
[ -z "${FAULT_RUN:-}" ] || gate_args+=(--fault-run "$FAULT_RUN" ${FAULT_STEPS:+--fault-steps "$FAULT_STEPS"})

if [ "$steps" = best ]; then
    $g1fall export "$run" --onnx g1fall/data/ours.onnx "${gate_args[@]}"
else
    $g1fall export "$run" --steps "$steps" --onnx g1fall/data/ours.onnx "${gate_args[@]}"
fi
# the README's tables: seed 0; seeds 1 and 2 check that its claims hold at other seeds (summaries only)
rm -rf results/shipped
$g1fall evaluate --scenario all --rollouts 4 --seed 0 --out results/shipped
$g1fall report results/shipped  # into results/shipped/report/ (ignored); the README shows three of its files
cp results/shipped/report/{aggregate.png,summary.md,distribution_stance-push_ours_minus_dpc.png} results/shipped/
for seed in 1 2; do
    $g1fall evaluate --scenario all --rollouts 4 --seed "$seed" --out "eval/shipped_seed$seed"
    cp "eval/shipped_seed$seed/summary.json" "results/shipped/summary_seed$seed.json"
    cp "eval/shipped_seed$seed/configs.csv" "results/shipped/configs_seed$seed.csv"
done
# generalisation grids (results/generalisation/README.md)
$g1fall evaluate --scenario stance-push --forces 450,650 --directions 22.5,112.5,202.5,292.5 --rollouts 4 --out eval/gen/stance
$g1fall evaluate --scenario walk-push --forces 600 --speeds 0.3,0.6 --directions 22.5,112.5,202.5,292.5 --rollouts 4 --out eval/gen/walkpush
$g1fall evaluate --scenario walk-break --broken right_hip_yaw,right_hip_roll,right_hip_pitch,right_knee,right_ankle_pitch,right_ankle_roll --rollouts 4 --out eval/gen/walkbreak
for g in stance walkpush walkbreak; do cp "eval/gen/$g/summary.json" "results/generalisation/${g}_summary.json"; done
# robustness to physics shifts, and standing where a hold stands (detector trigger)
rm -rf results/robustness
$g1fall evaluate --scenario all --robustness --rollouts 4 --seed 0 --out results/robustness
$g1fall report results/robustness
cp results/robustness/report/{robustness.png,summary.md} results/robustness/
rm -rf eval/standing
$g1fall evaluate --scenario walk-break --speeds 0.15 --trigger both -a baseline -a dpc -a crouch -a ours -a ours-a0 \
    --rollouts 4 --seed 0 --out eval/standing --workers 1
cp eval/standing/{configs.csv,run.json,summary.json} results/standing/  # its README.md table: reread by hand
# every algorithm with the oracle trigger and under the fall detector (README "Deployment": its prose is reread by
# hand; results/targets.py checks the deployed system, ours@det, on it)
rm -rf eval/deployed results/shipped/deployed
$g1fall evaluate --scenario all --trigger both --rollouts 4 --seed 0 --out eval/deployed
$g1fall report eval/deployed
mkdir -p results/shipped/deployed
cp eval/deployed/{configs.csv,run.json,summary.json} results/shipped/deployed/
cp eval/deployed/report/summary.md results/detector/trigger_summary.md
.venv/bin/python results/targets.py > results/shipped/targets.md  # issue #13's targets at the three seeds
.venv/bin/python results/update_readme.py
echo "shipped $run at $steps steps; now reread the README prose around the generated sections"
