# Mini twin of ../../realistic/no_info_bot_dsr.yaml (sizes of ../base/sizes.yaml, budget of ../base/sizes_realistic.yaml).
inherit: [../../realistic/no_info_bot_dsr.yaml, ../base/sizes_realistic.yaml]
