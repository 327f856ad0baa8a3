# Mini twin of ../../semi_idealized/aux_ib.yaml (sizes and budget of ../base/sizes.yaml).
inherit: [../../semi_idealized/aux_ib.yaml, ../base/sizes.yaml]
