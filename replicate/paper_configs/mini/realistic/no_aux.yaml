# Mini twin of ../../realistic/no_aux.yaml (sizes and budget of ../base/sizes.yaml).
inherit: [../../realistic/no_aux.yaml, ../base/sizes.yaml]
