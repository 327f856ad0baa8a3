# Mini No AUX Loss: IB, no aux losses.
inherit: aux_ib.yaml
agent: {use_aux: false}
