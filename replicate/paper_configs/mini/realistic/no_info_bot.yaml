# Mini twin of ../../realistic/no_info_bot.yaml (sizes and budget of ../base/sizes.yaml).
inherit: [../../realistic/no_info_bot.yaml, ../base/sizes.yaml]
