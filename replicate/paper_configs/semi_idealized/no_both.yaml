# No Both = Baseline: no aux losses, no IB. Feeds Table 1 row 1, Table 2 row 1 and Fig. 3 (120M frames).
inherit: aux_ib.yaml
agent: {use_aux: false, use_ib: false}
