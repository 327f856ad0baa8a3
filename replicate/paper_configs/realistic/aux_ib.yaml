# AUX+IB in the realistic setting (actuation and depth noise, no sliding), on the encoder of ../pretrain_realistic.yaml.
# Feeds Table 3 row 3 and the realistic ablation curves (Fig. A1 runs them with DSR; 350M frames, the text's budget).
inherit: [../semi_idealized/aux_ib.yaml, ../base/realistic.yaml]
train: {total_frames: 350000000}
