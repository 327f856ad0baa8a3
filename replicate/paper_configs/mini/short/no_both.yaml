# Mini No Both (baseline) on short episodes: no aux losses, no IB; same budget as aux_ib.yaml.
inherit: aux_ib.yaml
agent: {use_aux: false, use_ib: false}
