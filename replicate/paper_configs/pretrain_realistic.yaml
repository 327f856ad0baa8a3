# Encoder pretraining in the realistic setting: pretrain.yaml with the actuation and depth noise of base/realistic.yaml
# (the authors' encoder was probably trained with noise, docs/agent.md §12). Feeds every realistic experiment.
inherit: [pretrain.yaml, base/realistic.yaml]
