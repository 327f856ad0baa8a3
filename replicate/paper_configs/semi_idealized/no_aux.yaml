# No AUX Loss: IB, no aux losses (as coded, beta * KL is still trained). Feeds Table 1 row 3 and Fig. 3 (120M frames).
inherit: aux_ib.yaml
agent: {use_aux: false}
