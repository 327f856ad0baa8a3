# The core mini grid (v2): the four Table-1 agents x 2 settings, 5 seeds of No Both and AUX+IB (the headline pair)
# and 3 of No Info Bot and No AUX, on the two mini encoders (whose GPS+Compass agents, evaluated, are the top rows of
# Tables 2-3). `replicate ablate paper_configs/grids/mini_core.yaml`; the realistic cells need the Redwood table
# ($REPLICATE_REDWOOD_TABLE). Shares results/mini with mini.yaml: a cell done in one is done in both. Feeds the
# notebooks' Tables 1 and 3 and the ablation curves (docs/grid.md).
run_root: runs/grid/mini
results: results/mini
seeds: [0, 1, 2, 3, 4]
# the final eval on all 504 val episodes; each snapshot on 168 (28 a val scene); the paths of the first 50 (Fig. A8)
eval: {episodes: 0, curve_episodes: 168, trajectories: 50}
experiments:
  pretrain/semi_idealized: {config: paper_configs/mini/pretrain.yaml, kind: pretrain, seeds: [0]}
  pretrain/realistic: {config: paper_configs/mini/pretrain_realistic.yaml, kind: pretrain, seeds: [0]}
  semi_idealized/no_both: {config: paper_configs/mini/semi_idealized/no_both.yaml, encoder: pretrain/semi_idealized}
  semi_idealized/aux_ib: {config: paper_configs/mini/semi_idealized/aux_ib.yaml, encoder: pretrain/semi_idealized}
  semi_idealized/no_info_bot: {config: paper_configs/mini/semi_idealized/no_info_bot.yaml, encoder: pretrain/semi_idealized, seeds: [0, 1, 2]}
  semi_idealized/no_aux: {config: paper_configs/mini/semi_idealized/no_aux.yaml, encoder: pretrain/semi_idealized, seeds: [0, 1, 2]}
  realistic/no_both: {config: paper_configs/mini/realistic/no_both.yaml, encoder: pretrain/realistic}
  realistic/aux_ib: {config: paper_configs/mini/realistic/aux_ib.yaml, encoder: pretrain/realistic}
  realistic/no_info_bot: {config: paper_configs/mini/realistic/no_info_bot.yaml, encoder: pretrain/realistic, seeds: [0, 1, 2]}
  realistic/no_aux: {config: paper_configs/mini/realistic/no_aux.yaml, encoder: pretrain/realistic, seeds: [0, 1, 2]}
