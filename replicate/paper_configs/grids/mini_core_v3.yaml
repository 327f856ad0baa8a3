# The core of grid v3 (docs/grid.md §9): the first ten experiments of mini_v3.yaml, line for line, so its cells are
# that grid's cells (a cell done in one is done in both). It runs them before the extras: the four Table-1 agents x
# 2 settings at 5 / 3 seeds, then `mini_v3.yaml` runs what is left. `replicate ablate
# paper_configs/grids/mini_core_v3.yaml` from a clean worktree; the realistic cells need the Redwood table.
run_root: runs/grid/mini_v3
results: results/mini_v3
seeds: [0, 1, 2, 3, 4]
eval: {episodes: 0, curve_episodes: 168, trajectories: 50}
sets:
  - train.snapshot_every=204800
experiments:
  # the core grid
  pretrain/semi_idealized: {config: paper_configs/mini/pretrain.yaml, kind: pretrain, seeds: [0]}
  pretrain/realistic: {config: paper_configs/mini/pretrain_realistic.yaml, kind: pretrain, seeds: [0]}
  semi_idealized/no_both: {config: paper_configs/mini/semi_idealized/no_both.yaml, encoder: pretrain/semi_idealized,
                           sets: &semi [train.total_frames=1536000, train.snapshot_every=192000]}
  semi_idealized/aux_ib: {config: paper_configs/mini/semi_idealized/aux_ib.yaml, encoder: pretrain/semi_idealized,
                          sets: *semi}
  semi_idealized/no_info_bot: {config: paper_configs/mini/semi_idealized/no_info_bot.yaml,
                               encoder: pretrain/semi_idealized, seeds: [0, 1, 2], sets: *semi}
  semi_idealized/no_aux: {config: paper_configs/mini/semi_idealized/no_aux.yaml, encoder: pretrain/semi_idealized,
                          seeds: [0, 1, 2], sets: *semi}
  # seed 0 of the realistic pair keeps three snapshots for the wall probe along training (results/probes/README.md §8)
  realistic/no_both: {config: paper_configs/mini/realistic/no_both.yaml, encoder: pretrain/realistic,
                      sets: &realistic [train.total_frames=1536000, train.snapshot_every=192000], keep_snapshots: &keep [384000, 960000, 1536000]}
  realistic/aux_ib: {config: paper_configs/mini/realistic/aux_ib.yaml, encoder: pretrain/realistic, sets: *realistic,
                     keep_snapshots: *keep}
  realistic/no_info_bot: {config: paper_configs/mini/realistic/no_info_bot.yaml, encoder: pretrain/realistic,
                          seeds: [0, 1, 2], sets: *realistic}
  realistic/no_aux: {config: paper_configs/mini/realistic/no_aux.yaml, encoder: pretrain/realistic, seeds: [0, 1, 2],
                     sets: *realistic}
