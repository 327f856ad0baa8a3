# Mini twin of ../../realistic/aux_ib_dsr.yaml (sizes and budget of ../base/sizes.yaml).
inherit: [../../realistic/aux_ib_dsr.yaml, ../base/sizes.yaml]
