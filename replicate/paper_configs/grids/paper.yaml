# The paper's experiments at paper scale (Gibson-like procedural scenes unless data.scenes_dir points at real ones;
# 120M / 300M / 350M frames; 8 DD-PPO workers each). Meant for a cluster: `replicate ablate paper_configs/grids/paper.yaml
# --backend slurm` runs each cell as one SLURM job with torchrun inside (docs/grid.md).
run_root: runs/grid/paper
results: results/paper
seeds: [0]
eval: {episodes: 0, curve_episodes: 200}
experiments:
  pretrain/semi_idealized: {config: paper_configs/pretrain.yaml, kind: pretrain}
  pretrain/realistic: {config: paper_configs/pretrain_realistic.yaml, kind: pretrain}
  semi_idealized/no_both: {config: paper_configs/semi_idealized/no_both.yaml, encoder: pretrain/semi_idealized}
  semi_idealized/no_info_bot: {config: paper_configs/semi_idealized/no_info_bot.yaml, encoder: pretrain/semi_idealized}
  semi_idealized/no_aux: {config: paper_configs/semi_idealized/no_aux.yaml, encoder: pretrain/semi_idealized}
  semi_idealized/aux_ib: {config: paper_configs/semi_idealized/aux_ib.yaml, encoder: pretrain/semi_idealized}
  semi_idealized/aux_ib_dsr: {config: paper_configs/semi_idealized/aux_ib_dsr.yaml, encoder: pretrain/semi_idealized}
  semi_idealized/no_info_bot_dsr: {config: paper_configs/semi_idealized/no_info_bot_dsr.yaml, encoder: pretrain/semi_idealized}
  semi_idealized/odometry: {config: paper_configs/semi_idealized/odometry.yaml, kind: odometry, encoder: pretrain/semi_idealized}
  realistic/no_both: {config: paper_configs/realistic/no_both.yaml, encoder: pretrain/realistic}
  realistic/no_info_bot: {config: paper_configs/realistic/no_info_bot.yaml, encoder: pretrain/realistic}
  realistic/no_aux: {config: paper_configs/realistic/no_aux.yaml, encoder: pretrain/realistic}
  realistic/aux_ib: {config: paper_configs/realistic/aux_ib.yaml, encoder: pretrain/realistic}
  realistic/aux_ib_dsr: {config: paper_configs/realistic/aux_ib_dsr.yaml, encoder: pretrain/realistic}
  realistic/no_info_bot_dsr: {config: paper_configs/realistic/no_info_bot_dsr.yaml, encoder: pretrain/realistic}
  realistic/beta1: {config: paper_configs/realistic/beta1.yaml, encoder: pretrain/realistic}
  realistic/beta_decay: {config: paper_configs/realistic/beta_decay.yaml, encoder: pretrain/realistic}
  semi_idealized/aux_ib_scratch: {config: paper_configs/semi_idealized/aux_ib_scratch.yaml}
  realistic/odometry: {config: paper_configs/realistic/odometry.yaml, kind: odometry, encoder: pretrain/realistic}
  realistic/odometry_clean_depth: {config: paper_configs/realistic/odometry_clean_depth.yaml, kind: odometry, encoder: pretrain/realistic}
