# CPU twin of the semi-idealized setting: same task semantics (actions, agent, success distance, reward, noise
# models), smaller images, small procedural apartments, a shorter episode distance range and a small agent.
inherit: ../semi_idealized.yaml
sim:
  width: 64
  height: 64
  goal_field_cache: true   # the goals' distance fields on disk (~0.15 MB each): every new process starts warm
scenes:
  preset: mini
  count: 12
data:
  scenes_dir: data/scenes/mini
  episodes_dir: data/episodes/mini
episodes:
  per_scene: {train: 200, val: 50, test: 25}
  generator:
    furthest_dist_limit: 5.0   # geodesic 1-5 m (paper: 1-30 m on Gibson)
agent:              # the mini agent: same architecture, narrower (docs/agent.md §2 sizes in ../semi_idealized.yaml)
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
ppo:               # mini-scale PPO: 16 envs x 32 steps = 512 frames per update; lr 1e-3 instead of 2.5e-4
  num_envs: 8       # per DD-PPO worker: 2 workers x 8 envs = 16 envs per update (one process: --set ppo.num_envs=16)
  num_steps: 32
  ppo_epochs: 2
  num_minibatches: 2
  lr: 1.0e-3
train:
  checkpoint_every: 10
  workers: 2        # two 1-thread DD-PPO processes (docs/ddppo.md): on 2 cores more frames/s than one process
  threads: 1        # with 2 torch threads (README, train.workers)
eval:
  num_envs: 8
