# Grid v3 (issue 37 step 4, docs/grid.md §9): every mini experiment of mini.yaml at the budgets of screen 5
# (results/screens/README.md §5), at one commit and one code hash. The first ten experiments are the core grid
# (Table 1 at 5 / 3 seeds); the rest are the extras, as in mini.yaml.
# - 1,536,000 frames an agent in both settings (2.1x v2's semi-idealized budget, 2.5x its realistic one). Semi-
#   idealized AUX+IB has no flat point within the screen's 4x, and at the speeds grid v2's cells measured over their
#   whole runs (567 / 490 frames/s; 464 for the scratch cells) equal budgets of 1,638,400 take the whole grid past
#   its 42 h. So both settings get the largest equal budget that fits, and the report says where the curves stand.
# - Agents: a snapshot every 192,000 frames (8 a run; v2: 102,400), each on the 168 curve episodes. The pretrainings
#   keep the 204,800 they ran with.
# `replicate ablate paper_configs/grids/mini_v3.yaml` from a clean worktree (docs/grid.md §1). `mini_core_v3.yaml` holds
# the first ten experiments line for line and runs them first; this file then runs the extras.
run_root: runs/grid/mini_v3
results: results/mini_v3
seeds: [0, 1, 2, 3, 4]
eval: {episodes: 0, curve_episodes: 168, trajectories: 50}
sets:
  - train.snapshot_every=204800
experiments:
  # the core grid
  pretrain/semi_idealized: {config: paper_configs/mini/pretrain.yaml, kind: pretrain, seeds: [0]}
  pretrain/realistic: {config: paper_configs/mini/pretrain_realistic.yaml, kind: pretrain, seeds: [0]}
  semi_idealized/no_both: {config: paper_configs/mini/semi_idealized/no_both.yaml, encoder: pretrain/semi_idealized,
                           sets: &semi [train.total_frames=1536000, train.snapshot_every=192000]}
  semi_idealized/aux_ib: {config: paper_configs/mini/semi_idealized/aux_ib.yaml, encoder: pretrain/semi_idealized,
                          sets: *semi}
  semi_idealized/no_info_bot: {config: paper_configs/mini/semi_idealized/no_info_bot.yaml,
                               encoder: pretrain/semi_idealized, seeds: [0, 1, 2], sets: *semi}
  semi_idealized/no_aux: {config: paper_configs/mini/semi_idealized/no_aux.yaml, encoder: pretrain/semi_idealized,
                          seeds: [0, 1, 2], sets: *semi}
  # seed 0 of the realistic pair keeps three snapshots for the wall probe along training (results/probes/README.md §8)
  realistic/no_both: {config: paper_configs/mini/realistic/no_both.yaml, encoder: pretrain/realistic,
                      sets: &realistic [train.total_frames=1536000, train.snapshot_every=192000], keep_snapshots: &keep [384000, 960000, 1536000]}
  realistic/aux_ib: {config: paper_configs/mini/realistic/aux_ib.yaml, encoder: pretrain/realistic, sets: *realistic,
                     keep_snapshots: *keep}
  realistic/no_info_bot: {config: paper_configs/mini/realistic/no_info_bot.yaml, encoder: pretrain/realistic,
                          seeds: [0, 1, 2], sets: *realistic}
  realistic/no_aux: {config: paper_configs/mini/realistic/no_aux.yaml, encoder: pretrain/realistic, seeds: [0, 1, 2],
                     sets: *realistic}
  # the extras
  semi_idealized/aux_ib_dsr: {config: paper_configs/mini/semi_idealized/aux_ib_dsr.yaml,
                              encoder: pretrain/semi_idealized, seeds: [0, 1, 2], sets: *semi}
  realistic/aux_ib_dsr: {config: paper_configs/mini/realistic/aux_ib_dsr.yaml, encoder: pretrain/realistic,
                         seeds: [0, 1, 2], sets: *realistic}
  semi_idealized/no_info_bot_dsr: {config: paper_configs/mini/semi_idealized/no_info_bot_dsr.yaml,
                                   encoder: pretrain/semi_idealized, seeds: [0], sets: *semi}
  realistic/no_info_bot_dsr: {config: paper_configs/mini/realistic/no_info_bot_dsr.yaml, encoder: pretrain/realistic,
                              seeds: [0], sets: *realistic}
  realistic/beta1: {config: paper_configs/mini/realistic/beta1.yaml, encoder: pretrain/realistic, seeds: [0],
                    sets: *realistic}
  # beta decays over the same share of the budget as at paper scale (25-50M of 350M frames: 1/14 each)
  realistic/beta_decay: {config: paper_configs/mini/realistic/beta_decay.yaml, encoder: pretrain/realistic,
                         seeds: [0], sets: [train.total_frames=1536000, train.snapshot_every=192000, agent.beta_unit=budget,
                                            agent.beta_decay_start=0.0714286, agent.beta_decay_steps=0.0714286]}
  semi_idealized/aux_ib_scratch: {config: paper_configs/mini/semi_idealized/aux_ib_scratch.yaml, seeds: [0, 1, 2],
                                  sets: *semi}
  semi_idealized/odometry: {config: paper_configs/mini/semi_idealized/odometry.yaml, kind: odometry,
                            encoder: pretrain/semi_idealized, seeds: [0, 1, 2]}
  realistic/odometry: {config: paper_configs/mini/realistic/odometry.yaml, kind: odometry, encoder: pretrain/realistic,
                       seeds: [0, 1, 2]}
  # Table 3's clean-depth row: the odometry baseline as Datta et al.'s realistic numbers were made (docs/odometry.md §6)
  realistic/odometry_clean_depth: {config: paper_configs/mini/realistic/odometry_clean_depth.yaml, kind: odometry,
                                   encoder: pretrain/realistic, seeds: [0, 1, 2]}
