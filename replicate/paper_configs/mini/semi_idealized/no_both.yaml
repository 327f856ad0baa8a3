# Mini twin of ../../semi_idealized/no_both.yaml (sizes and budget of ../base/sizes.yaml).
inherit: [../../semi_idealized/no_both.yaml, ../base/sizes.yaml]
