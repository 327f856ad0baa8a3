# Mini twin of ../../realistic/beta_decay.yaml (sizes of ../base/sizes.yaml, budget of ../base/sizes_realistic.yaml).
inherit: [../../realistic/beta_decay.yaml, ../base/sizes_realistic.yaml]
# beta decays over the same share of the budget as at paper scale (25-50M of 350M frames):
agent: {beta_decay_start: 43886, beta_decay_steps: 43886}
