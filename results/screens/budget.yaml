# Screen 4 of issue 23 (results/screens/README.md): how far must the agents train for the semi-idealized
# AUX+IB / No Both Success ratio to approach the paper's (5.9x; the issue asks >= 3x), and where do their curves
# flatten? AUX+IB and No Both on the semi-idealized 3x encoder of screen 1, 2x the v1 agent budget (819,200 frames),
# val curves every 102,400 frames on 168 val episodes spread over the 6 val scenes, the end on all 504; one seed
# each (the same seed: the same first episodes). `replicate ablate results/screens/budget.yaml`.
run_root: runs/grid/screen_budget
results: results/screens/budget
seeds: [0]
eval: {episodes: 0, curve_episodes: 168}
sets:
  - scenes.count=16
  - scenes.splits=[0.5, 0.375, 0.125]
  - data.scenes_dir=data/scenes/mini_v2
  - data.episodes_dir=data/episodes/mini_v2
  - "episodes.per_scene={train: 200, val: 84, test: 25}"
  - task.max_episode_steps=100
  - train.total_frames=819200
experiments:
  semi_idealized/aux_ib:
    config: paper_configs/mini/semi_idealized/aux_ib.yaml
    encoder: results/mini/pretrain/semi_idealized/seed0/encoder.pt
  semi_idealized/no_both:
    config: paper_configs/mini/semi_idealized/no_both.yaml
    encoder: results/mini/pretrain/semi_idealized/seed0/encoder.pt
