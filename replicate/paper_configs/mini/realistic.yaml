# CPU twin of the realistic setting: the mini semi-idealized twin plus the HC2020 noise of ../realistic.yaml.
inherit: semi_idealized.yaml
sim:
  allow_sliding: false
  actuation: pyrobot
  noise_robot: LoCoBot
  noise_controller: Proportional
  noise_multiplier: 0.5
  redwood: v017_cuda
  redwood_multiplier: 1.0
