# AUX+IB with the encoder trained from scratch instead of the frozen pretrained one. Feeds Fig. A2 and the text's
# 59.68 (pretrained) vs 20.9 (scratch) SPL at 120M.
inherit: aux_ib.yaml
agent: {encoder: scratch}
