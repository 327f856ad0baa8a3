# Mini AUX+IB: aux losses + IB on the frozen mini-pretrained encoder, semi-idealized mini setting (1-5 m episodes).
# Needs --set train.encoder_path=RUN/encoder.pt from `replicate pretrain --config paper_configs/mini/pretrain.yaml`.
# The IB sees the goal in the agent's frame (agent.privileged: gps_compass, the paper's text; docs/agent.md §11
# row 10); beta ramps 0.01 -> 10 log-linearly (docs/agent.md §7) over 30-60 % of the run's own budget (frames or
# minutes, whichever is used up first). What this setting gave: figures/README.md (mini_ablation_curves.png); the
# setting in which AUX+IB beats No Both is short/aux_ib.yaml.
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
