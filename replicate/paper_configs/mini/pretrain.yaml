# Encoder pretraining (paper Sec. 4.1): a PointNav agent WITH GPS+Compass (the goal is given from the current pose),
# no IB, no aux losses, encoder trained from scratch; `replicate pretrain` saves its backbone as RUN/encoder.pt.
# Mini scale: the learning rate decays linearly to 0 over the run's budget (habitat-baselines' linear decay; the
# authors' YAML keeps it constant). What it gave: figures/README.md (mini_pretrain_curves.png).
inherit: semi_idealized.yaml
agent:
  encoder: scratch
  use_ib: false
  use_aux: false
  no_aux_goal: raw
ppo:
  lr_decay: linear
train:
  goal_sensor: pointgoal_with_gps_compass
  total_frames: 1000000
  max_minutes: 30
