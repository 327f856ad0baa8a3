# Mini No Info Bot on short episodes: aux losses, no IB.
inherit: aux_ib.yaml
agent: {use_ib: false}
