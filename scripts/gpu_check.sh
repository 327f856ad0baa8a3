#!/usr/bin/env bash
# The GPU check: the paper-scale config (640x360 depth, ResNet-18 with 32 base planes, LSTM 512) for a
# few PPO updates of one DD-PPO worker on the GPU, printing frames/s and the time split. Needs procedural
# Gibson-like data, made first.
set -euo pipefail
cd "$(dirname "$0")/.."
python3 -m venv .venv >/dev/null 2>&1 || true
.venv/bin/pip install -q -e . >/dev/null
nvidia-smi --query-gpu=name,memory.total --format=csv,noheader || true
D=${OUT:-/tmp}/gpu_data
SETS=(--set data.scenes_dir=$D/scenes --set data.episodes_dir=$D/episodes --set scenes.count=4
      --set "episodes.per_scene={train: 30, val: 5, test: 5}")
.venv/bin/replicate scenes --config paper_configs/semi_idealized/aux_ib.yaml "${SETS[@]}"
.venv/bin/replicate episodes --config paper_configs/semi_idealized/aux_ib.yaml "${SETS[@]}"
.venv/bin/replicate bench train --config paper_configs/semi_idealized/aux_ib.yaml "${SETS[@]}" --set train.workers=1 \
  --set ppo.num_steps=32 --updates 3 --json | tail -1 | tee ${OUT:-/tmp}/gpu_bench_train.json
