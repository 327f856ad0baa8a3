# The odometry baseline (Datta et al.; Tables 2-3, docs/odometry.md): the semi_idealized GPS+Compass agent of ../pretrain.yaml
# on the integrated estimate of a visual-odometry model trained on depth pairs it collects in this setting. A grid's
# `kind: odometry` experiment (paper_configs/grids/) collects, trains the VO model and evaluates with this file.
inherit: [../pretrain.yaml]
vo:
  pairs: 50000   # depth pairs from the train split (256x256 uint8: 6.5 GB in memory)
