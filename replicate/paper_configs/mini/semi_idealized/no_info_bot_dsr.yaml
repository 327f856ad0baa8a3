# Mini twin of ../../semi_idealized/no_info_bot_dsr.yaml (sizes and budget of ../base/sizes.yaml).
inherit: [../../semi_idealized/no_info_bot_dsr.yaml, ../base/sizes.yaml]
