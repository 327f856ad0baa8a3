# Encoder pretraining at paper scale (paper Sec. 4.1; docs/agent.md §11 row 20): the GPS+Compass PointNav agent, no IB,
# no aux, encoder trained; its backbone (RUN/encoder.pt) is frozen for every later run.
inherit: semi_idealized.yaml
agent:
  encoder: scratch
  use_ib: false
  use_aux: false
  no_aux_goal: raw
train:
  goal_sensor: pointgoal_with_gps_compass
  total_frames: 120000000
