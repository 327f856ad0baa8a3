# Mini twin of ../../semi_idealized/no_aux.yaml (sizes and budget of ../base/sizes.yaml).
inherit: [../../semi_idealized/no_aux.yaml, ../base/sizes.yaml]
