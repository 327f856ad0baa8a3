# Mini twin of ../../realistic/no_aux.yaml (sizes of ../base/sizes.yaml, budget of ../base/sizes_realistic.yaml).
inherit: [../../realistic/no_aux.yaml, ../base/sizes_realistic.yaml]
