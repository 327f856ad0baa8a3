# AUX+IB ("ours"): aux losses and the information bottleneck (beta = 10), no DSR, on the frozen encoder of
# ../pretrain.yaml (--set train.encoder_path=RUN/encoder.pt). Feeds Table 1 row 4 and Fig. 3 (120M frames).
inherit: [../base/semi_idealized.yaml, ../base/agent.yaml]
train: {total_frames: 120000000}
