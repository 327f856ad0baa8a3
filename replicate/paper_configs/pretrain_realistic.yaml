# Encoder pretraining in the realistic setting: pretrain.yaml with the actuation and depth noise of base/realistic.yaml
# (the paper does not say how its encoder was trained; docs/agent.md §13). Feeds every realistic experiment
# (Tables 3-4, Figs. 4 right, A1, A4-A7 right, A9, A10).
inherit: [pretrain.yaml, base/realistic.yaml]
