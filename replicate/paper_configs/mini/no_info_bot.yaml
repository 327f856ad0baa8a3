# Mini No Info Bot: aux losses, no IB.
inherit: aux_ib.yaml
agent: {use_ib: false}
