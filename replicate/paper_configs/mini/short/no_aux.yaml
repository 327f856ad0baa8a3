# Mini No AUX Loss on short episodes: IB, no aux losses.
inherit: aux_ib.yaml
agent: {use_aux: false}
