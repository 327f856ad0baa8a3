# AUX+IB ("ours", paper Table 1 row 4): aux losses on, information bottleneck on (beta = 10), no DSR, frozen
# pretrained encoder; 120M frames for the ablation table. Set train.encoder_path to a pretrain run's encoder.pt.
inherit: semi_idealized.yaml
agent:
  use_aux: true
  use_ib: true
  encoder: pretrained
train:
  total_frames: 120000000
