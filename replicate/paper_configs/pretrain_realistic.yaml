# Encoder pretraining in the realistic setting: pretrain.yaml with the actuation and depth noise of base/realistic.yaml
# (the authors' encoder was probably trained with noise, docs/agent.md §13). Feeds every realistic experiment
# (Tables 3-4, Figs. 4 right, A1, A4-A7 right, A9, A10).
inherit: [pretrain.yaml, base/realistic.yaml]
