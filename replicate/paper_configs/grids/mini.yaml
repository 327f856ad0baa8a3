# Every mini experiment (v2): the core grid (mini_core.yaml: Table 1 at 5 / 3 seeds) plus, at 3 seeds, DSR in both
# settings, the scratch encoder (semi-idealized) and the odometry baseline (both settings), and 1 seed each of No
# Info Bot with DSR (both settings), beta = 1 and beta decay (realistic). Feeds every table and figure of the
# notebooks.
# `replicate ablate paper_configs/grids/mini.yaml` (docs/grid.md).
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
  semi_idealized/aux_ib_dsr: {config: paper_configs/mini/semi_idealized/aux_ib_dsr.yaml, encoder: pretrain/semi_idealized, seeds: [0, 1, 2]}
  realistic/aux_ib_dsr: {config: paper_configs/mini/realistic/aux_ib_dsr.yaml, encoder: pretrain/realistic, seeds: [0, 1, 2]}
  semi_idealized/no_info_bot_dsr: {config: paper_configs/mini/semi_idealized/no_info_bot_dsr.yaml, encoder: pretrain/semi_idealized, seeds: [0]}
  realistic/no_info_bot_dsr: {config: paper_configs/mini/realistic/no_info_bot_dsr.yaml, encoder: pretrain/realistic, seeds: [0]}
  # beta = 1 at seed 0 only: its KL per element at 5-15 % of training was 2.2e-04, below claims.KL_SHUT, so by the
  # rule set before any extra ran (results/README.md, "The extras") its seeds 1-2 are cut
  realistic/beta1: {config: paper_configs/mini/realistic/beta1.yaml, encoder: pretrain/realistic, seeds: [0]}
  realistic/beta_decay: {config: paper_configs/mini/realistic/beta_decay.yaml, encoder: pretrain/realistic, seeds: [0]}
  semi_idealized/aux_ib_scratch: {config: paper_configs/mini/semi_idealized/aux_ib_scratch.yaml, seeds: [0, 1, 2]}
  semi_idealized/odometry: {config: paper_configs/mini/semi_idealized/odometry.yaml, kind: odometry, encoder: pretrain/semi_idealized, seeds: [0, 1, 2]}
  realistic/odometry: {config: paper_configs/mini/realistic/odometry.yaml, kind: odometry, encoder: pretrain/realistic, seeds: [0, 1, 2]}
  # Table 3's clean-depth row: the odometry baseline as Datta et al.'s realistic numbers were made (docs/odometry.md §6)
  realistic/odometry_clean_depth: {config: paper_configs/mini/realistic/odometry_clean_depth.yaml, kind: odometry, encoder: pretrain/realistic, seeds: [0, 1, 2]}
