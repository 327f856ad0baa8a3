# Mini twin of ../pretrain.yaml (the GPS+Compass agent whose frozen backbone every semi-idealized mini experiment uses;
# results/mini/ ships the encoder the reference runs used).
inherit: [../pretrain.yaml, base/sizes.yaml]
train:
  total_frames: 1228800   # 3x the v1 mini budget: the ceiling reaches 95 % val Success (docs/agent.md §13)
  snapshot_every: 204800  # the ceiling's curve: a snapshot every 1/6 of the budget
