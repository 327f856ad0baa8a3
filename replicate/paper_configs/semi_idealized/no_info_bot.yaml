# No Info Bot: aux losses, no IB (z ~ N(0, I); agent.no_ib=softplus_prior for the authors' sigma).
# Feeds Table 1 row 2 and Fig. 3 (120M frames).
inherit: aux_ib.yaml
agent: {use_ib: false}
