# No Info Bot, realistic: aux losses, no IB. Feeds the realistic ablation (Fig. A1; 350M frames).
inherit: aux_ib.yaml
agent: {use_ib: false}
