# Mini twin of ../../realistic/beta1.yaml (sizes of ../base/sizes.yaml, budget of ../base/sizes_realistic.yaml).
inherit: [../../realistic/beta1.yaml, ../base/sizes_realistic.yaml]
