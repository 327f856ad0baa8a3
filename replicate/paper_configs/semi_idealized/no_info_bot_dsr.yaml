# No Info Bot with DSR: the comparison of Figs. A4-A7 (SPL and the aux losses, AUX+IB vs No Info Bot; 300M).
inherit: aux_ib_dsr.yaml
agent: {use_ib: false}
