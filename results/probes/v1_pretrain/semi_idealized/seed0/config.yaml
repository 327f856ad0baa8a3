sim:
  width: 64
  height: 64
  hfov: 70.0
  sensor_height: 0.88
  min_depth: 0.1
  max_depth: 10.0
  normalize_depth: true
  agent_radius: 0.18
  agent_height: 0.88
  max_climb: 0.2
  cell_size: 0.05
  geodesic_upsample: 2
  goal_field_cache: true
  forward_step: 0.25
  turn_angle: 30.0
  allow_sliding: true
  actuation: none
  noise_robot: LoCoBot
  noise_controller: Proportional
  noise_multiplier: 0.5
  redwood: 'off'
  redwood_multiplier: 1.0
  redwood_table: ''
  up_axis: y
  floor_y: null
task:
  success_distance: 0.36
  max_episode_steps: 50
  goal_coords: cartesian
  success_cmp: lt
  softspl_clamp: true
  reward:
    slack: -0.001
    success_reward: 2.5
    dsr: false
    stop_step: full_reward
scenes:
  preset: mini
  count: 12
  seed: 0
  splits:
  - 0.7
  - 0.15
  - 0.15
  format: glb
episodes:
  per_scene:
    train: 200
    val: 250
    test: 25
  seed: 0
  generator:
    closest_dist_limit: 1.0
    furthest_dist_limit: 3.0
    geodesic_to_euclid_min_ratio: 1.1
    number_retries_per_target: 10
    island_radius_limit: 1.5
    same_floor_tolerance: 0.5
    legacy_retry_bug: false
    max_targets: 100000
data:
  scenes_dir: data/scenes/mini
  episodes_dir: data/episodes/mini
agent:
  backbone_planes: 8
  backbone_groups: 4
  avg_pool: 1
  compression_channels: '16'
  compression_flat: 2048
  visual_dim: 96
  flow_hidden: 64
  flow_dim: 32
  hidden: 128
  lstm_layers: 2
  aux_hidden: 64
  goal_embed_dim: 32
  ib_hidden: 128
  latent_dim: 32
  combine_dim: 32
  trunk_dim: 64
  use_ib: false
  no_ib: unit_prior
  eval_z: prior
  privileged: gps_compass
  use_aux: false
  no_aux_goal: raw
  goal_update: gps_and_compass
  delta_target: agent_frame
  angular_clamp: 0.99
  flow_reset: embed_zero
  ego_head: linear
  kl_reduction: mean
  aux_reduction: mean
  subsample_frac: 0.2
  beta_schedule: constant
  beta: 10.0
  beta_start: 0.01
  beta_final: 10.0
  beta_decay_start: 25000000.0
  beta_decay_steps: 25000000.0
  beta_unit: frames
  encoder: scratch
  eps: 1.0e-06
ppo:
  lr: 0.001
  eps: 1.0e-05
  gamma: 0.99
  gae_lambda: 0.95
  clip: 0.2
  ppo_epochs: 4
  num_minibatches: 2
  value_coef: 0.5
  entropy_coef: 0.01
  max_grad_norm: 0.5
  num_steps: 32
  num_envs: 8
  use_clipped_value_loss: true
  normalize_advantages: false
  lr_decay: linear
train:
  total_frames: 409600
  max_minutes: 0.0
  split: train
  goal_sensor: pointgoal_with_gps_compass
  encoder_path: ''
  checkpoint_every: 10
  snapshot_every: 102400
  threads: 1
  workers: 2
  sync_frac: 0.6
  min_rollout_frac: 0.25
eval:
  split: val
  num_episodes: 0
  num_envs: 8
  deterministic: false
seed: 0
