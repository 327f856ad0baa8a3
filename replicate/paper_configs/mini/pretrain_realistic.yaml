# Mini twin of ../pretrain_realistic.yaml (the encoder of every realistic mini experiment).
inherit: [../pretrain_realistic.yaml, base/sizes.yaml]
train:
  total_frames: 1228800   # 3x the v1 mini budget: the ceiling reaches 85 % val Success (docs/agent.md §13)
  snapshot_every: 204800  # the ceiling's curve: a snapshot every 1/6 of the budget
