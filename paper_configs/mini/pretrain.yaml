# Encoder pretraining (paper Sec. 5): a PointNav agent WITH GPS+Compass (the goal is given from the current pose),
# no IB, no aux losses, encoder trained from scratch; `replicate pretrain` saves its backbone as RUN/encoder.pt.
inherit: semi_idealized.yaml
agent:
  encoder: scratch
  use_ib: false
  use_aux: false
  no_aux_goal: raw
train:
  goal_sensor: pointgoal_with_gps_compass
  total_frames: 600000
  max_minutes: 30
