# The realistic budget probe (results/probes/README.md): the mini realistic AUX+IB at 2.5x the mini budget
# (1,024,000 frames), on the v1 realistic encoder (v1_pretrain/). `replicate ablate results/probes/realistic_long.yaml`.
run_root: runs/grid/probe_realistic_long
results: results/probes/realistic_long
seeds: [0]
eval: {episodes: 0, curve_episodes: 100}
experiments:
  realistic/aux_ib: {config: paper_configs/mini/realistic/aux_ib.yaml, encoder: results/probes/v1_pretrain/realistic/seed0/encoder.pt, sets: [train.total_frames=1024000, train.snapshot_every=204800]}
