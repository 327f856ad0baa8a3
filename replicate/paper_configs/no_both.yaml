# No Both = Baseline (Table 1 row 1): no aux losses, no IB.
inherit: aux_ib.yaml
agent: {use_aux: false, use_ib: false}
