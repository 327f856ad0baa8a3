# Mini twin of ../../realistic/aux_ib_dsr.yaml (sizes of ../base/sizes.yaml, budget of ../base/sizes_realistic.yaml).
inherit: [../../realistic/aux_ib_dsr.yaml, ../base/sizes_realistic.yaml]
