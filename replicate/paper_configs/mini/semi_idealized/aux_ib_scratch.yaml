# Mini twin of ../../semi_idealized/aux_ib_scratch.yaml (sizes and budget of ../base/sizes.yaml).
inherit: [../../semi_idealized/aux_ib_scratch.yaml, ../base/sizes.yaml]
