# The paper's semi-idealized setting (docs/agent.md §1), a base the experiment files inherit (it names no agent or
# budget of its own): HC2020 embodiment, noise-free depth and actuation, sliding on. Depth 640x360, HFOV 70, camera
# 0.88 m, radius 0.18 m, 0.25 m / 30 deg actions, success 0.36 m, 500 steps, Gibson-like scenes, 1-30 m episodes.
sim:
  width: 640
  height: 360
  hfov: 70.0
  allow_sliding: true
  actuation: none
  redwood: "off"
task:
  success_distance: 0.36
  max_episode_steps: 500
  goal_coords: cartesian
  reward:
    slack: -0.001   # the authors' code (paper text: 0.01, `--set task.reward.slack=-0.01`)
    success_reward: 2.5
    dsr: false      # AUX+IB; AUX+IB+DSR sets true
scenes:
  preset: gibson
  count: 40
data:
  scenes_dir: data/scenes/gibson
  episodes_dir: data/episodes/gibson
episodes:
  per_scene: {train: 1000, val: 25, test: 25}
ppo:               # the paper's DD-PPO shape: 8 workers x 6 envs x 96 steps = 4,608 frames per update
  num_envs: 6
  num_steps: 96
train:
  workers: 8        # 8 processes on one machine (one per GPU); under torchrun, its --nproc_per_node decides
  snapshot_every: 10000000   # a policy snapshot every 10M frames: the val curves
