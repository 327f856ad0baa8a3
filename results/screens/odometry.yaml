# Screen 3 of issue 23 / issue 24 (results/screens/README.md): the odometry baseline on the GPS+Compass agents
# of screen 1 (realistic; semi-idealized at 3x: their policy.pt, from each cell's final checkpoint), on the v2 data with the
# 100-step limit: 20,000 depth pairs collected on the train split, the VO model trained on them, then the agent
# evaluated on all 504 val episodes with the integrated VO estimate for its sensor, 20 of them traced for the drift.
# Its two cells moved to results/mini/*/odometry/seed0 (the grid v2's seed-0 odometry cells).
# `replicate ablate results/screens/odometry.yaml` from a clean worktree (with the v2 data made as in the README).
# The two policy.pt it drives left the tree after 28359da (docs/grid.md §9): put them back first, e.g.
# `git show 28359da:results/mini/pretrain/realistic/seed0/policy.pt > results/mini/pretrain/realistic/seed0/policy.pt`.
run_root: runs/grid/screen_odometry
results: results/screens/odometry
seeds: [0]
eval: {episodes: 0, curve_episodes: 0, trajectories: 20}
sets:
  - scenes.count=16
  - scenes.splits=[0.5, 0.375, 0.125]
  - data.scenes_dir=data/scenes/mini_v2
  - data.episodes_dir=data/episodes/mini_v2
  - "episodes.per_scene={train: 200, val: 84, test: 25}"
  - task.max_episode_steps=100
experiments:
  realistic/odometry:
    config: paper_configs/mini/realistic/odometry.yaml
    kind: odometry
    encoder: results/mini/pretrain/realistic/seed0/policy.pt
  semi_idealized/odometry:
    config: paper_configs/mini/semi_idealized/odometry.yaml
    kind: odometry
    encoder: results/mini/pretrain/semi_idealized/seed0/policy.pt
