# Mini twin of ../../realistic/no_info_bot.yaml (sizes of ../base/sizes.yaml, budget of ../base/sizes_realistic.yaml).
inherit: [../../realistic/no_info_bot.yaml, ../base/sizes_realistic.yaml]
