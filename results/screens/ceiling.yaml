# Screen 1 of issue 23 (results/screens/README.md): the GPS+Compass ceiling of each setting on the candidate v2 mini
# data (16 scenes: 8 train, 6 val, 2 test; 84 val episodes a scene), with a 100-step limit, evaluated every 204,800
# frames on all 504 val episodes, so one run gives the ceiling at every budget up to its own. Realistic: 3x the v1
# mini budget (1,228,800 frames); semi-idealized: 2x (819,200 frames, to fit the session it ran in; its v1-data
# screen reached 88.8 % at 1x); semi_idealized_3x: the semi-idealized cell again at the realistic cell's 3x
# (1,228,800 frames), since 2x fell short of 95 %.
# Its realistic and semi_idealized_3x cells are the v2 grid's pretrainings: they moved to results/mini/pretrain/
# (realistic, semi_idealized), so a rerun of this file would train them again here.
# Made from a clean worktree: `replicate ablate results/screens/ceiling.yaml` (after `replicate scenes` and
# `replicate episodes` with the same --set lines).
run_root: runs/grid/screen_ceiling
results: results/screens/ceiling
seeds: [0]
eval: {episodes: 0, curve_episodes: 0}
experiments:
  pretrain/realistic:
    config: paper_configs/mini/pretrain_realistic.yaml
    kind: pretrain
    sets:
      - scenes.count=16
      - scenes.splits=[0.5, 0.375, 0.125]
      - data.scenes_dir=data/scenes/mini_v2
      - data.episodes_dir=data/episodes/mini_v2
      - "episodes.per_scene={train: 200, val: 84, test: 25}"
      - task.max_episode_steps=100
      - train.total_frames=1228800
      - train.snapshot_every=204800
  pretrain/semi_idealized:
    config: paper_configs/mini/pretrain.yaml
    kind: pretrain
    sets:
      - scenes.count=16
      - scenes.splits=[0.5, 0.375, 0.125]
      - data.scenes_dir=data/scenes/mini_v2
      - data.episodes_dir=data/episodes/mini_v2
      - "episodes.per_scene={train: 200, val: 84, test: 25}"
      - task.max_episode_steps=100
      - train.total_frames=819200
      - train.snapshot_every=204800
  pretrain/semi_idealized_3x:
    config: paper_configs/mini/pretrain.yaml
    kind: pretrain
    sets:
      - scenes.count=16
      - scenes.splits=[0.5, 0.375, 0.125]
      - data.scenes_dir=data/scenes/mini_v2
      - data.episodes_dir=data/episodes/mini_v2
      - "episodes.per_scene={train: 200, val: 84, test: 25}"
      - task.max_episode_steps=100
      - train.total_frames=1228800
      - train.snapshot_every=204800
