# The paper's semi-idealized setting (docs/agent.md §1): HC2020 embodiment, noise-free depth and actuation, sliding on.
# Depth 640x360, HFOV 70, camera 0.88 m, radius 0.18 m, 0.25 m / 30 deg actions, success 0.36 m, 500 steps.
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
