#!/usr/bin/env bash
# Snapshot one ablation run into results/ablation/snapshot/VARIANT_seedSEED/ (committed) with results/snapshot.sh:
# its small files, its latest checkpoint (start.sh resumes from it) and, as an exported ONNX file, the candidate that
# leads by selection_rule.md so far (first candidate 2,500,000). Once a run is done and picked, only its pick stays
# committed.
#   results/ablation/snapshot.sh full 0
set -euo pipefail
cd "$(dirname "$0")/../.."
variant=${1:-}; seed=${2:-}
run=logs/ablation/$variant/seed$seed/ppo/G1Fall-v0_1
[ $# -eq 2 ] && [ -d "$run/checkpoints" ] || { echo "bad arguments '$*': no checkpoints in '$run'; accepted: VARIANT SEED of a run start.sh began" >&2; exit 2; }
exec results/snapshot.sh "$run" "results/ablation/snapshot/${variant}_seed$seed" 2500000
