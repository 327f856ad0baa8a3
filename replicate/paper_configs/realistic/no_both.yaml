# No Both = Baseline, realistic. Feeds Table 3 row 1 and the realistic ablation (Fig. A1; 350M frames).
inherit: aux_ib.yaml
agent: {use_aux: false, use_ib: false}
