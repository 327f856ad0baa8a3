# The demo's live half (`replicate demo`, `make demo`): AUX+IB and No Both, seed 0, on the mini encoder the reference
# runs used (results/mini, committed), in the semi-idealized mini setting. Same configs, seed and encoder as the
# reference cells, so the numbers land beside theirs at the same frame counts.
run_root: runs/demo
results: runs/demo/results
seeds: [0]
eval: {episodes: 0, curve_episodes: 100}
experiments:
  semi_idealized/aux_ib: {config: paper_configs/mini/semi_idealized/aux_ib.yaml,
                          encoder: results/mini/pretrain/semi_idealized/seed0/encoder.pt}
  semi_idealized/no_both: {config: paper_configs/mini/semi_idealized/no_both.yaml,
                           encoder: results/mini/pretrain/semi_idealized/seed0/encoder.pt}
