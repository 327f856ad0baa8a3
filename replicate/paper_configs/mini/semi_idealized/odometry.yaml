# Mini twin of ../../semi_idealized/odometry.yaml (sizes and budget of ../base/sizes.yaml).
inherit: [../../semi_idealized/odometry.yaml, ../base/sizes.yaml]
