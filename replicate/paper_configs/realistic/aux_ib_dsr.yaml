# AUX+IB+DSR, realistic ("ours + DSR", the authors' train.sh). Feeds Table 3 row 4, Table 4's model, Fig. 4 right
# (KL, beta = 10), Figs. A4, A6 right (350M frames).
inherit: aux_ib.yaml
task: {reward: {dsr: true}}
