# Mini twin of ../../realistic/no_both.yaml (sizes of ../base/sizes.yaml, budget of ../base/sizes_realistic.yaml).
inherit: [../../realistic/no_both.yaml, ../base/sizes_realistic.yaml]
