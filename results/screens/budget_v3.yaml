# Screen 5 (issue 37, results/screens/README.md §5): where do the learning curves of the headline pair flatten? One
# seed per agent on the v2 encoders. Semi-idealized AUX+IB and No Both to 2,867,200 frames (4x v2's 716,800), then
# the realistic pair to 4,300,800 (2.9x grid v3's semi-idealized budget of 1,536,000, rounded down to a snapshot;
# the paper gives the realistic agents 2.9x). A snapshot every 204,800 frames on the 168 curve episodes, the end on
# all 504. "Flat" at F: the slope of val Success over the four snapshots up to F is under 1 point per 100k frames
# (replicate.analysis.learning `flat_point`); each run's learning rate decays linearly over its own budget, so a
# flat point is read at least a third of the budget before its end. `replicate ablate results/screens/budget_v3.yaml`.
run_root: runs/grid/screen_budget_v3
results: results/screens/budget_v3
seeds: [0]
eval: {episodes: 0, curve_episodes: 168}
sets:
  - train.snapshot_every=204800
experiments:
  semi_idealized/aux_ib:
    config: paper_configs/mini/semi_idealized/aux_ib.yaml
    encoder: results/mini/pretrain/semi_idealized/seed0/encoder.pt
    sets: [train.total_frames=2867200]
  semi_idealized/no_both:
    config: paper_configs/mini/semi_idealized/no_both.yaml
    encoder: results/mini/pretrain/semi_idealized/seed0/encoder.pt
    sets: [train.total_frames=2867200]
  realistic/aux_ib:
    config: paper_configs/mini/realistic/aux_ib.yaml
    encoder: results/mini/pretrain/realistic/seed0/encoder.pt
    sets: [train.total_frames=4300800]
  realistic/no_both:
    config: paper_configs/mini/realistic/no_both.yaml
    encoder: results/mini/pretrain/realistic/seed0/encoder.pt
    sets: [train.total_frames=4300800]
