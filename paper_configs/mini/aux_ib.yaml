# Mini AUX+IB: aux losses + IB (beta = 10) on the frozen mini-pretrained encoder, semi-idealized mini setting.
# Needs --set train.encoder_path=RUN/encoder.pt from `replicate pretrain --config paper_configs/mini/pretrain.yaml`.
inherit: semi_idealized.yaml
agent: {use_aux: true, use_ib: true, encoder: pretrained}
train: {total_frames: 350000, max_minutes: 15}
