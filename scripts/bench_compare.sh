#!/usr/bin/env bash
# Training frames/s of an old commit against this checkout, measured one after the other on this machine:
#
#   scripts/bench_compare.sh OLD_COMMIT [--config CFG] [more `replicate bench train` options, e.g. --updates 6]
#
# CFG defaults to paper_configs/mini/short/aux_ib.yaml and is taken from each tree (the old commit's own file). The
# old commit is checked out into a temporary git worktree; both benches run from this checkout's root, so they read
# the same episodes (made first with this checkout's code if the config's split is missing) and the same cache, each
# importing its own tree's `replicate` with this checkout's venv (python -P: the root is not put first on
# sys.path). Prints both JSON lines and the speed-up.
set -euo pipefail
old=${1:?usage: scripts/bench_compare.sh OLD_COMMIT [--config CFG] [bench train options]}
shift
root=$(cd "$(dirname "$0")/.." && pwd)
py=${PYTHON:-$root/.venv/bin/python}
config=paper_configs/mini/short/aux_ib.yaml
if [ "${1:-}" = "--config" ]; then config=$2; shift 2; fi
cd "$root"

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
for side in old new; do
  tree=$root
  [ "$side" = old ] && tree=$tmp/old
  PYTHONPATH="$tree" "$py" -P -m replicate.cli bench train --config "$tree/$config" --json "$@" | tail -n 1 \
    > "$tmp/$side.json"
  echo "$side $(git -C "$tree" rev-parse --short HEAD): $(cat "$tmp/$side.json")"
done
"$py" - "$tmp/old.json" "$tmp/new.json" <<'EOF'
import json
import sys

old, new = (json.load(open(p)) for p in sys.argv[1:])
print(f"frames/s: old {old['fps']}, new {new['fps']}: {new['fps'] / old['fps']:.2f}x; "
      f"ratio to the bound: old {old['ratio']}, new {new['ratio']}")
EOF
