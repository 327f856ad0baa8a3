# Mini twin of ../../semi_idealized/no_info_bot.yaml (sizes and budget of ../base/sizes.yaml).
inherit: [../../semi_idealized/no_info_bot.yaml, ../base/sizes.yaml]
