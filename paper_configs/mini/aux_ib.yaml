# Mini AUX+IB: aux losses + IB on the frozen mini-pretrained encoder, semi-idealized mini setting.
# Needs --set train.encoder_path=RUN/encoder.pt from `replicate pretrain --config paper_configs/mini/pretrain.yaml`.
# beta follows the shape of the authors' YAML schedule (0.01 -> 10 log-linearly, paper.md §7; there 25M + 25M
# frames) over the run's own budget: 0.01 for the first 25 %, ramping to 10 at 60 %, then 10. The budget is the
# frame or minute limit, whichever is used up first, so the schedule fits a run cut short by max_minutes.
# A constant beta = 10 (train.sh) closed the bottleneck within 30k mini frames (KL ~1e-5).
inherit: semi_idealized.yaml
agent:
  use_aux: true
  use_ib: true
  encoder: pretrained
  beta_schedule: loglinear
  beta_unit: budget
  beta_start: 0.01
  beta_final: 10.0
  beta_decay_start: 0.25
  beta_decay_steps: 0.35
train: {total_frames: 350000, max_minutes: 15}
