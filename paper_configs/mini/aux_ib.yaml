# Mini AUX+IB: aux losses + IB on the frozen mini-pretrained encoder, semi-idealized mini setting.
# Needs --set train.encoder_path=RUN/encoder.pt from `replicate pretrain --config paper_configs/mini/pretrain.yaml`.
#
# Two switches follow the paper's text instead of the authors' code (paper.md §11 rows 10, 11): the IB sees the
# goal in the agent's frame (privileged: gps_compass) and the predicted pose re-expresses the goal in the
# predicted agent frame (goal_update: pose). With the code's semantics both inputs are in the start frame and are
# of use only once the agent tracks its own heading; at the mini budget that agent reached val Success 0.01.
#
# beta follows the shape of the authors' YAML schedule (0.01 -> 10 log-linearly, paper.md §7; there 25M + 25M of
# 120M frames) over the run's own budget: 0.01 for the first 35 %, ramping to 10 at 70 %, then 10. The budget is
# the frame or the minute limit, whichever is used up first. A constant beta = 10 (train.sh) closed the
# bottleneck within 30k mini frames (KL ~1e-5).
inherit: semi_idealized.yaml
agent:
  use_aux: true
  use_ib: true
  encoder: pretrained
  privileged: gps_compass
  goal_update: pose
  beta_schedule: loglinear
  beta_unit: budget
  beta_start: 0.01
  beta_final: 10.0
  beta_decay_start: 0.35
  beta_decay_steps: 0.35
train: {total_frames: 1000000, max_minutes: 15}
