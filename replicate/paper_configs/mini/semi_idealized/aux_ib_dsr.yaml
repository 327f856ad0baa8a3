# Mini twin of ../../semi_idealized/aux_ib_dsr.yaml (sizes and budget of ../base/sizes.yaml).
inherit: [../../semi_idealized/aux_ib_dsr.yaml, ../base/sizes.yaml]
