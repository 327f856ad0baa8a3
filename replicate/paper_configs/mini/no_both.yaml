# Mini No Both (baseline): no aux losses, no IB; same budget as mini/aux_ib.yaml.
inherit: aux_ib.yaml
agent: {use_aux: false, use_ib: false}
