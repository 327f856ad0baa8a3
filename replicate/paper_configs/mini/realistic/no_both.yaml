# Mini twin of ../../realistic/no_both.yaml (sizes and budget of ../base/sizes.yaml).
inherit: [../../realistic/no_both.yaml, ../base/sizes.yaml]
