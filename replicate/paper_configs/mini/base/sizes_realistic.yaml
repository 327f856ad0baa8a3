# The mini scale of the realistic agents: the sizes of sizes.yaml, and their own budget (docs/agent.md §13: the core
# grid's hours; the paper gives its realistic agents 2.9x the semi-idealized budget, 350M against 120M frames).
inherit: sizes.yaml
train:
  total_frames: 614400   # 1,200 updates
