# Mini twin of ../../realistic/odometry.yaml (sizes and budget of ../base/sizes.yaml).
inherit: [../../realistic/odometry.yaml, ../base/sizes.yaml]
