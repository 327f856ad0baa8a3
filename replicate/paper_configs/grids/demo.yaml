# The demo's live half (`replicate demo`, `make demo`): AUX+IB and No Both, seed 0, on the mini encoder the reference
# runs used (results/mini, committed), in the semi-idealized mini setting. Same configs, seed and encoder as the
# reference cells, stopped at the first snapshot at which the reference's paired interval over all its seeds excludes
# 0, read from the reference when the demo runs (replicate/experiments.py `demo_stop`; a train.stop_frames set here
# would be kept instead). The learning rate still decays over the whole budget, so the run is a prefix of the
# reference's, and its numbers land beside the reference's snapshot at the same frame count, on the same 168 val
# episodes (28 from each val scene).
run_root: runs/demo
results: runs/demo/results
seeds: [0]
sets: []
eval: {episodes: 168, curve_episodes: 168, trajectories: 0}
experiments:
  semi_idealized/aux_ib: {config: paper_configs/mini/semi_idealized/aux_ib.yaml,
                          encoder: results/mini/pretrain/semi_idealized/seed0/encoder.pt}
  semi_idealized/no_both: {config: paper_configs/mini/semi_idealized/no_both.yaml,
                           encoder: results/mini/pretrain/semi_idealized/seed0/encoder.pt}
