# No Info Bot (Table 1 row 2): aux losses on, IB off (z ~ N(0, I); --set agent.no_ib=softplus_prior for the authors' sigma).
inherit: aux_ib.yaml
agent: {use_ib: false}
