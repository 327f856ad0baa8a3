# Encoder pretraining, semi-idealized (paper Sec. 4.1; docs/agent.md §11 row 20). Feeds every semi-idealized
# experiment (Tables 1-2, Figs. 3, 4 left, A2-A7: its backbone RUN/encoder.pt is frozen for them) and, evaluated
# without GPS+Compass or with it, the ceiling row of the notebooks. The GPS+Compass PointNav agent: no IB, no aux,
# encoder trained from scratch. Budget: the paper gives none; 120M frames like the ablation.
inherit: [base/semi_idealized.yaml, base/agent.yaml]
agent:
  encoder: scratch
  use_ib: false
  use_aux: false
  no_aux_goal: raw
train:
  goal_sensor: pointgoal_with_gps_compass
  total_frames: 120000000
