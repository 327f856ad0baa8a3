# Mini AUX+IB: aux losses + IB on the frozen mini-pretrained encoder, semi-idealized mini setting.
# Needs --set train.encoder_path=RUN/encoder.pt from `replicate pretrain --config paper_configs/mini/pretrain.yaml`.
#
# The IB sees the goal in the agent's frame, as the paper's text says (privileged: gps_compass, paper.md §11
# row 10): with the code's start-frame goal the agent can use the privileged input only once it tracks its own
# heading, and at the mini budget that agent reached val Success 0.01. The predicted GPS updates the goal in the
# start frame as in the code (goal_update: code); with the paper's text (goal_update: pose) the goal is also
# rotated by the compass head, which did not learn at this budget (angular error ~1 rad), and the agent fell to
# Success 0 once the bottleneck closed.
#
# beta follows the shape of the authors' YAML schedule (0.01 -> 10 log-linearly, paper.md §7; there 25M + 25M of
# 120M frames) over the run's own budget: 0.01 for the first 30 %, ramping to 10 at 60 %, then 10. The budget is
# the frame or the minute limit, whichever is used up first. A constant beta = 10 (train.sh) closed the
# bottleneck within 30k mini frames (KL ~1e-5).
#
# Measured with this file (15 min, 428,544 frames, 100 val episodes): val Success 0.00, SoftSPL 0.107; the
# training Success peaks at 0.56 while the bottleneck is open and falls to 0 as it closes, because the
# self-tracking error stays ~1 m at this budget (scripts/dead_reckoning.py: long episodes cut into 32-step
# rollouts are what the heads fail to learn from). With 2 DD-PPO workers (the mini default now): 507,392 frames in
# 15 min, val Success 0.01 +- 0.02, SoftSPL 0.183; the same fall as the bottleneck closes.
# On 1-3 m episodes with the paper's constant beta = 10 and 4 PPO epochs (short/aux_ib.yaml) AUX+IB beats No Both.
inherit: semi_idealized.yaml
agent:
  use_aux: true
  use_ib: true
  encoder: pretrained
  privileged: gps_compass
  beta_schedule: loglinear
  beta_unit: budget
  beta_start: 0.01
  beta_final: 10.0
  beta_decay_start: 0.30
  beta_decay_steps: 0.30
train: {total_frames: 1000000, max_minutes: 15}
