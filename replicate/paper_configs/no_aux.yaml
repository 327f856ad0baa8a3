# No AUX Loss (Table 1 row 3): IB on, aux losses off (as coded, beta * KL is still trained).
inherit: aux_ib.yaml
agent: {use_aux: false}
