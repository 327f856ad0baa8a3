# Screen 6 (issue 37 step 3, results/screens/README.md §6), a probe only: does realistic AUX+IB still fall behind No
# Both when its aux losses weigh a tenth? Their sum is 10-13x the PPO part of the loss in the v2 cells, so 0.1 brings
# the two to par. Seed 0 on the v2 encoder at v2's realistic budget (614,400 frames), its end on all 504 val
# episodes, snapshots every 102,400 on the 168 curve episodes; beside it the v2 reference cells of seed 0 (AUX+IB
# 6.2 %, No Both 11.3 %). No grid agent changes with it. `replicate ablate results/screens/aux_scale.yaml`.
run_root: runs/grid/screen_aux_scale
results: results/screens/aux_scale
seeds: [0]
eval: {episodes: 0, curve_episodes: 168, trajectories: 50}
sets:
  - train.snapshot_every=102400
experiments:
  realistic/aux_ib_aux_scale_0.1:
    config: paper_configs/mini/realistic/aux_ib.yaml
    encoder: results/mini/pretrain/realistic/seed0/encoder.pt
    sets: [agent.aux_scale=0.1]
