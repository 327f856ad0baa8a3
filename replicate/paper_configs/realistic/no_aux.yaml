# No AUX Loss, realistic: IB, no aux losses. Feeds the realistic ablation (Fig. A1; 350M frames).
inherit: aux_ib.yaml
agent: {use_aux: false}
