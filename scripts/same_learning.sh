#!/usr/bin/env bash
# Does a speed change leave learning unchanged? Train the same config with the same seeds on an old commit and on
# this checkout, at the same frame budget, and compare training Success / SPL at equal frames (docs/performance.md §4):
#
#   scripts/same_learning.sh OLD_COMMIT [--config CFG] [--seeds "0 1 2"] [--frames N] [--out DIR]
#
# CFG defaults to paper_configs/mini/semi_idealized/aux_ib.yaml (its shipped 2 DD-PPO workers; a relative CFG is
# read from each tree, an absolute one is the same file for both; a tree from before that file existed, then
# paper_configs/mini/short/aux_ib.yaml, needs one it can read). The encoder is a random frozen backbone saved once and
# given to both sides; N defaults to 122880 frames. Runs go to DIR (default runs/same_learning) as old-s<seed> and
# new-s<seed>; a rerun skips finished runs and resumes killed ones. Each side runs from its own tree (python -P),
# on this checkout's episodes. Prints the comparison (replicate.analysis.learning
# `same_learning`): per frame window, the mean over seeds of each side and the paired difference with its 95 % CI.
set -euo pipefail
old=${1:?usage: scripts/same_learning.sh OLD_COMMIT [--config CFG] [--seeds "0 1 2"] [--frames N] [--out DIR]}
shift
root=$(cd "$(dirname "$0")/.." && pwd)
py=${PYTHON:-$root/.venv/bin/python}
config=paper_configs/mini/semi_idealized/aux_ib.yaml
seeds="0 1 2"
frames=122880
out=$root/runs/same_learning
while [ $# -gt 0 ]; do
  case $1 in
    --config) config=$2; shift 2 ;;
    --seeds) seeds=$2; shift 2 ;;
    --frames) frames=$2; shift 2 ;;
    --out) out=$2; shift 2 ;;
    *) echo "unknown option $1" >&2; exit 2 ;;
  esac
done
mkdir -p "$out"
out=$(cd "$out" && pwd)
cd "$root"
in_tree() { case $config in /*) echo "$config" ;; *) echo "$1/$config" ;; esac; }  # CFG as TREE reads it
read -r episodes scenes < <(PYTHONPATH="$root" "$py" -c "import sys; from pathlib import Path
from replicate.config import load_config
c = load_config(sys.argv[1]); print(Path(c.data.episodes_dir).resolve(), Path(c.data.scenes_dir).resolve())" "$config")
if [ ! -d "$episodes/train" ]; then
  PYTHONPATH="$root" "$py" -m replicate.cli scenes --config "$config" >&2
  PYTHONPATH="$root" "$py" -m replicate.cli episodes --config "$config" >&2
fi
if [ ! -f "$out/encoder.pt" ]; then  # a random frozen backbone, the same for every run
  PYTHONPATH="$root" "$py" - "$config" "$out/encoder.pt" <<'PY'
import sys

import torch

from replicate.agent.policy import Policy
from replicate.config import load_config
from replicate.io import atomic_write_bytes

cfg = load_config(sys.argv[1])
torch.manual_seed(0)
path = sys.argv[2] + ".tmp"
torch.save({"backbone": Policy(cfg.agent, cfg.sim.height, cfg.sim.width).backbone_state_dict()}, path)
atomic_write_bytes(sys.argv[2], open(path, "rb").read())
PY
  rm -f "$out/encoder.pt.tmp"
fi
tmp=$(mktemp -d)
git worktree add -q --detach "$tmp/old" "$old"
trap 'git -C "$root" worktree remove --force "$tmp/old"; rm -rf "$tmp"' EXIT
for seed in $seeds; do
  for side in old new; do
    tree=$root
    [ "$side" = old ] && tree=$tmp/old
    run=$out/$side-s$seed
    [ -f "$run/done" ] && continue
    resume=()
    [ -f "$run/checkpoint.pt" ] && resume=(--resume)
    echo "$(date +%T) $side seed $seed" >&2
    (cd "$tree" && PYTHONPATH="$tree" "$py" -P -m replicate.cli train --config "$(in_tree "$tree")" --seed "$seed" \
      --set train.encoder_path="$out/encoder.pt" --set train.total_frames="$frames" --set train.max_minutes=0 \
      --set data.episodes_dir="$episodes" --set data.scenes_dir="$scenes" --run-dir "$run" \
      "${resume[@]}") > "$out/$side-s$seed.out" 2>&1
    touch "$run/done"
  done
done
PYTHONPATH="$root" "$py" -c "import sys; from replicate.analysis.learning import same_learning
print(same_learning(sys.argv[1], sys.argv[2].split()))" "$out" "$seeds"
