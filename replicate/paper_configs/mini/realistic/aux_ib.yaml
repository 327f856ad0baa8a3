# Mini twin of ../../realistic/aux_ib.yaml (sizes and budget of ../base/sizes.yaml).
inherit: [../../realistic/aux_ib.yaml, ../base/sizes.yaml]
