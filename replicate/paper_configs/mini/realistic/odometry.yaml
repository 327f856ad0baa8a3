# Mini twin of ../../realistic/odometry.yaml (sizes of ../base/sizes.yaml; the budget of its agent, ../pretrain_realistic.yaml).
inherit: [../../realistic/odometry.yaml, ../pretrain_realistic.yaml]
