#!/usr/bin/env bash
# Training frames/s of an old commit against this checkout, on this machine, one after the other:
#
#   scripts/bench_compare.sh OLD_COMMIT [--config CFG] [--repeat R] [--updates U] [--set KEY=VALUE ...]
#
# Both sides are timed by this checkout's harness (replicate/bench.py and train/launch.py, copied into the old
# tree), so they measure the same thing: the config's DD-PPO workers training from a fresh policy, warm-up
# updates, then the timed ones.
# What differs is the training code (trainer, env, policy, PPO) of each tree. CFG (default
# paper_configs/mini/semi_idealized/aux_ib.yaml) is read from each tree; an absolute path is the same file for both
# (a tree from before that file existed, then paper_configs/mini/short/aux_ib.yaml, needs one it can read). The old
# commit is checked out into a temporary git worktree and run by its own `bench train` command with this harness
# (so pass only --updates and --set). Both run from this checkout's root with this checkout's venv (python -P:
# each imports its own tree), so they read the same episodes (made first with this checkout's code if missing) and
# the same goal-field cache, which one untimed old-side run warms first. Then R (default 2) old/new pairs; prints
# every JSON line, the mean frames/s of each side and the speed-up (docs/performance.md §1).
set -euo pipefail
old=${1:?usage: scripts/bench_compare.sh OLD_COMMIT [--config CFG] [--repeat R] [--updates U] [--set K=V ...]}
shift
root=$(cd "$(dirname "$0")/.." && pwd)
py=${PYTHON:-$root/.venv/bin/python}
config=paper_configs/mini/semi_idealized/aux_ib.yaml
repeat=2
updates=8
while [ $# -gt 0 ]; do
  case $1 in
    --config) config=$2; shift 2 ;;
    --repeat) repeat=$2; shift 2 ;;
    --updates) updates=$2; shift 2 ;;
    *) break ;;
  esac
done
cd "$root"
in_tree() { case $config in /*) echo "$config" ;; *) echo "$1/$config" ;; esac; }  # CFG as TREE reads it

episodes=$(PYTHONPATH="$root" "$py" -c "import sys; from replicate.config import load_config
c = load_config(sys.argv[1]); print(c.data.episodes_dir + '/' + c.train.split)" "$config")
if [ ! -d "$episodes" ]; then
  echo "making the config's scenes and episodes ($episodes) with this checkout's code" >&2
  PYTHONPATH="$root" "$py" -m replicate.cli scenes --config "$config" >&2
  PYTHONPATH="$root" "$py" -m replicate.cli episodes --config "$config" >&2
fi

tmp=$(mktemp -d)
git worktree add -q --detach "$tmp/old" "$old"
trap 'git -C "$root" worktree remove --force "$tmp/old"; rm -rf "$tmp"' EXIT
for f in bench.py train/launch.py; do  # this checkout's harness (and its worker launcher) over the old training code
  cp "$root/replicate/$f" "$tmp/old/replicate/$f"
done

side() {  # side old|new [options]
  local tree=$root
  [ "$1" = old ] && tree=$tmp/old
  shift
  PYTHONPATH="$tree" "$py" -P -m replicate.cli bench train --config "$(in_tree "$tree")" --updates "$updates" \
    --json "$@" | tail -n 1
}
echo "warming the goal-field cache (an untimed old-side run)" >&2
side old "$@" > /dev/null
for r in $(seq "$repeat"); do
  for s in old new; do
    side $s "$@" > "$tmp/$s$r.json"
    echo "$s $r: $(cat "$tmp/$s$r.json")"
  done
done
"$py" - "$tmp" "$repeat" "$(git -C "$tmp/old" rev-parse --short HEAD)" "$(git describe --always --dirty)" <<'PY'
import json
import sys
from statistics import mean

tmp, repeat, old_rev, new_rev = sys.argv[1], int(sys.argv[2]), sys.argv[3], sys.argv[4]
runs = {s: [json.load(open(f"{tmp}/{s}{r}.json")) for r in range(1, repeat + 1)] for s in ("old", "new")}
fps = {s: mean(x["fps"] for x in v) for s, v in runs.items()}
ratio = {s: mean(x["ratio"] for x in v) for s, v in runs.items()}
print(f"frames/s (mean of {repeat}): old {old_rev} {fps['old']:.1f}, new {new_rev} {fps['new']:.1f}: "
      f"{fps['new'] / fps['old']:.2f}x; ratio to the bound: old {ratio['old']:.3f}, new {ratio['new']:.3f}")
PY
