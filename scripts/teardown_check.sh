#!/usr/bin/env bash
# Does a finished DD-PPO training ever exit non-zero? Run N short 2-worker trainings back to back and count the
# runs whose exit code is not 0 (docs/ddppo.md "Ending a run"):
#
#   scripts/teardown_check.sh [N] [--config CFG] [--frames F] [--out DIR]
#
# N defaults to 50, CFG to paper_configs/mini/semi_idealized/aux_ib.yaml (its 2 DD-PPO workers x 8 envs), F to
# 1024 frames (2 updates); the encoder is the reference runs' frozen semi-idealized one. Each run
# goes to DIR/run (default runs/teardown_check), removed before the next. The data must exist (README: `replicate
# scenes` / `replicate episodes`). Prints one line per failed run with its exit code and last stderr line, then
# "teardown: K of N runs exited non-zero".
set -uo pipefail
n=50
config=paper_configs/mini/semi_idealized/aux_ib.yaml
frames=1024
encoder=results/mini/pretrain/semi_idealized/seed0/encoder.pt
root=$(cd "$(dirname "$0")/.." && pwd)
out=$root/runs/teardown_check
case ${1:-} in [0-9]*) n=$1; shift ;; esac
while [ $# -gt 0 ]; do
  case $1 in
    --config) config=$2; shift 2 ;;
    --frames) frames=$2; shift 2 ;;
    --out) out=$2; shift 2 ;;
    *) echo "unknown option $1" >&2; exit 2 ;;
  esac
done
replicate=${REPLICATE:-$root/.venv/bin/replicate}
cd "$root"
mkdir -p "$out"
failed=0
for i in $(seq 1 "$n"); do
  rm -rf "$out/run"
  "$replicate" train --config "$config" --set train.total_frames="$frames" --set train.encoder_path="$encoder" \
    --run-dir "$out/run" --seed "$i" >/dev/null 2>"$out/stderr.txt"
  rc=$?
  if [ "$rc" -ne 0 ]; then
    failed=$((failed + 1))
    echo "run $i: exit code $rc: $(tail -n 1 "$out/stderr.txt")"
  fi
done
rm -rf "$out/run"
echo "teardown: $failed of $n runs exited non-zero"
[ "$failed" -eq 0 ]
