# The paper's realistic setting (= HC2020, docs/agent.md §1): LoCoBot Proportional x0.5 actuation noise, Redwood depth
# noise, no sliding. Redwood mode v017_cuda is the habitat-sim 0.1.7 CUDA behaviour the paper most likely ran
# (docs/simulator.md §2.3); `fixed` is the corrected model. The distortion table is not shipped: give its path with
# sim.redwood_table or $REPLICATE_REDWOOD_TABLE.
inherit: semi_idealized.yaml
sim:
  allow_sliding: false
  actuation: pyrobot
  noise_robot: LoCoBot
  noise_controller: Proportional
  noise_multiplier: 0.5
  redwood: v017_cuda
  redwood_multiplier: 1.0
