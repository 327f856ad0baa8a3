# The mini scale (v2): what every mini twin changes from its paper-scale file, and nothing else (sizes and budgets,
# and the learning rate of the small agent; tests/test_config.py checks it; each departure and the screen behind it:
# docs/agent.md §13). 16 small procedural apartments (8 train, 6 val, 2 test), 64x64 depth, a narrower agent, short
# episodes (1-3 m geodesic, at most 100 steps), 16 envs x 32 steps per update, a frame budget. Make the data once:
#   replicate scenes --config paper_configs/mini/semi_idealized/aux_ib.yaml
#   replicate episodes --config paper_configs/mini/semi_idealized/aux_ib.yaml
sim:
  width: 64
  height: 64
  goal_field_cache: true   # the goals' distance fields on disk (~0.15 MB each): every new process starts warm
scenes:
  preset: mini
  count: 16
  splits: [0.5, 0.375, 0.125]   # 8 train, 6 val, 2 test scenes: val episodes from 6 scenes (docs/grid.md §4)
data:
  scenes_dir: data/scenes/mini_v2
  episodes_dir: data/episodes/mini_v2
episodes:
  per_scene: {train: 200, val: 84, test: 25}   # 6 val scenes x 84 = 504 val episodes
  generator:
    furthest_dist_limit: 3.0   # geodesic 1-3 m (paper: 1-30 m on Gibson)
task:
  max_episode_steps: 100       # paper: 500 for 1-30 m; 50 bound the GPS+Compass agent (docs/agent.md §13)
agent:              # the mini agent: same architecture, narrower (the paper-scale sizes: docs/agent.md §2)
  backbone_planes: 8
  backbone_groups: 4
  avg_pool: 1       # 64x64 -> a 2x2 backbone map (avg_pool 3 would leave 1x1)
  compression_channels: "16"
  visual_dim: 96
  flow_hidden: 64
  flow_dim: 32
  hidden: 128
  lstm_layers: 2
  aux_hidden: 64
  trunk_dim: 64
ppo:               # mini-scale PPO shape: 16 envs x 32 steps = 512 frames per update; lr 1e-3 for the small agent
  num_envs: 8       # per DD-PPO worker: 2 workers x 8 envs = 16 envs per update (one process: --set ppo.num_envs=16)
  num_steps: 32
  num_minibatches: 2
  lr: 1.0e-3
train:
  total_frames: 716800   # 1,400 updates: a semi-idealized mini agent's budget (docs/agent.md §13; ends on frames)
  max_minutes: 0
  checkpoint_every: 10
  snapshot_every: 102400 # a policy snapshot every 102,400 frames: the grid evaluates each for the val curves
  workers: 2        # two 1-thread DD-PPO processes (docs/ddppo.md): on 2 cores more frames/s than one process
  threads: 1
eval:
  num_envs: 8
vo:
  pairs: 20000      # the odometry baseline's depth pairs (paper scale 50,000 at 256x256; 64x64 here: 160 MB)
