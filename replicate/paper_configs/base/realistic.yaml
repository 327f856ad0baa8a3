# What the realistic setting (= HC2020, docs/agent.md §1) adds to base/semi_idealized.yaml: LoCoBot Proportional x0.5
# actuation noise, Redwood depth noise, no sliding. A base the realistic/ experiment files inherit after their
# semi-idealized twin. Redwood mode v017_cuda is the habitat-sim 0.1.7 CUDA behaviour the paper most likely ran
# (docs/simulator.md §2.3); `fixed` is the corrected model. The distortion table is not shipped: give its path with
# sim.redwood_table or $REPLICATE_REDWOOD_TABLE.
sim:
  allow_sliding: false
  actuation: pyrobot
  noise_robot: LoCoBot
  noise_controller: Proportional
  noise_multiplier: 0.5
  redwood: v017_cuda
  redwood_multiplier: 1.0
