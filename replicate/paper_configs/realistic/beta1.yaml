# AUX+IB+DSR, realistic, with a constant beta = 1 instead of 10. Feeds Fig. A9 (KL and SPL; 350M frames).
inherit: aux_ib_dsr.yaml
agent: {beta: 1.0}
