# Encoder pretraining (paper Sec. 5): a PointNav agent WITH GPS+Compass (the goal is given from the current pose),
# no IB, no aux losses, encoder trained from scratch; `replicate pretrain` saves its backbone as RUN/encoder.pt.
#
# Mini scale: the learning rate decays linearly to 0 over the run's budget (habitat-baselines' linear decay; the
# authors' YAML keeps it constant). Measured on the 2-core machine, 30 min, 2 DD-PPO workers x 8 envs: 801,792
# frames, val Success 0.97 +- 0.03 (100 episodes), SPL 0.48. With a constant 1e-3 the training Success peaked at
# 0.80 and fell back to 0.54 (val 0.56) by 600k frames; one 2-thread process reached val 0.82 in 30 min (520k).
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
