# No Info Bot with DSR, realistic: the text's 16.55 SPL against AUX+IB+DSR's 19.86; Figs. A4-A7 right (350M frames).
inherit: aux_ib_dsr.yaml
agent: {use_ib: false}
