# The realistic encoder probe (results/probes/README.md): the mini realistic AUX+IB with its encoder trained from
# scratch alongside the policy, as semi_idealized/aux_ib_scratch does, at the mini budget (409,600 frames).
# `replicate ablate results/probes/realistic_scratch.yaml` (needs $REPLICATE_REDWOOD_TABLE).
run_root: runs/grid/probe_realistic_scratch
results: results/probes/realistic_scratch
seeds: [0]
eval: {episodes: 0, curve_episodes: 100}
experiments:
  realistic/aux_ib_scratch: {config: paper_configs/mini/realistic/aux_ib.yaml, sets: [agent.encoder=scratch]}
