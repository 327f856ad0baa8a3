# Mini twin of ../pretrain_realistic.yaml (the encoder of every realistic mini experiment).
inherit: [../pretrain_realistic.yaml, base/sizes.yaml]
