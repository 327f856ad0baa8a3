# Mini twin of ../../realistic/no_info_bot_dsr.yaml (sizes and budget of ../base/sizes.yaml).
inherit: [../../realistic/no_info_bot_dsr.yaml, ../base/sizes.yaml]
