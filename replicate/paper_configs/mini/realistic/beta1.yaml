# Mini twin of ../../realistic/beta1.yaml (sizes and budget of ../base/sizes.yaml).
inherit: [../../realistic/beta1.yaml, ../base/sizes.yaml]
