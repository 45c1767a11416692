#!/usr/bin/env bash
# One run of the ablation (issue 50; selection_rule.md): VARIANT (a name of variants.yml) at training SEED (0 or 1),
# 5,000,000 env steps from scratch. Run the same command again to go on: it resumes the run in
# logs/ablation/VARIANT/seedSEED/ from its last checkpoint, or, where that folder is gone (another machine, a later
# day), from the committed snapshot results/ablation/snapshot/VARIANT_seedSEED/ (snapshot.sh writes it).
#   results/ablation/start.sh full 0
#   results/ablation/start.sh full 0 --dry-run     # print the command instead of running it
set -euo pipefail
cd "$(dirname "$0")/../.."
steps=5000000
names=$(.venv/bin/python -c "import yaml; print(' '.join(yaml.safe_load(open('results/ablation/variants.yml'))))")
variant=${1:-}; seed=${2:-}; dry=${3:-}
go() { if [ "$dry" = --dry-run ]; then echo "$*"; exit 0; fi; exec "$@"; }
if [ $# -lt 2 ] || [ $# -gt 3 ] || { [ $# -eq 3 ] && [ "$dry" != --dry-run ]; } || ! [[ " $names " == *" $variant "* ]] || ! [[ "$seed" =~ ^[01]$ ]]; then
  echo "bad arguments '$*'; accepted: VARIANT SEED [--dry-run], VARIANT one of: $names; SEED 0 or 1" >&2
  exit 2
fi
logs=logs/ablation/$variant/seed$seed
run=$logs/ppo/G1Fall-v0_1
snap=results/ablation/snapshot/${variant}_seed$seed
has_checkpoint() { compgen -G "$1/checkpoints/model_*_steps.zip" >/dev/null; }
if [ -d "$run" ] && ! has_checkpoint "$run" && [ "$dry" != --dry-run ]; then
  # a start that stopped before its first checkpoint holds nothing to go on from: start again in its place
  echo "start.sh: '$run' has no checkpoint; starting it again" >&2
  rm -rf "$run"
fi
if [ ! -d "$run" ] && [ -d "$snap" ]; then
  [ "$dry" = --dry-run ] && { echo "cp -r $snap $run && .venv/bin/g1fall train --resume $run --timesteps $steps"; exit 0; }
  mkdir -p "$logs/ppo" && cp -r "$snap" "$run" && rm -f "$run"/candidate_*.onnx
fi
if [ -d "$run" ]; then
  go .venv/bin/g1fall train --resume "$run" --timesteps "$steps"
fi
mapfile -t spec < <(.venv/bin/python - "$variant" <<'PY'
import sys, yaml
spec = yaml.safe_load(open("results/ablation/variants.yml"))[sys.argv[1]]
print(spec["hyperparams"])
for p in spec["params"]:
    print(p)
PY
)
params=()
for p in "${spec[@]:1}"; do params+=(-p "$p"); done
go .venv/bin/g1fall train --hyperparams "${spec[0]}" "${params[@]}" --timesteps "$steps" --seed "$seed" \
  --log-dir "$logs"
