# Mini twin of ../pretrain.yaml (the GPS+Compass agent whose frozen backbone every semi-idealized mini experiment uses;
# results/mini/ ships the encoder the reference runs used).
inherit: [../pretrain.yaml, base/sizes.yaml]
