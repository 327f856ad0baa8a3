# Mini twin of ../../semi_idealized/odometry.yaml (sizes of ../base/sizes.yaml; the budget of its agent, ../pretrain.yaml).
inherit: [../../semi_idealized/odometry.yaml, ../pretrain.yaml]
