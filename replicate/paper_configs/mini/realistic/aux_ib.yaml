# Mini twin of ../../realistic/aux_ib.yaml (sizes of ../base/sizes.yaml, budget of ../base/sizes_realistic.yaml).
inherit: [../../realistic/aux_ib.yaml, ../base/sizes_realistic.yaml]
