# Mini twin of ../../realistic/beta_decay.yaml (sizes and budget of ../base/sizes.yaml).
inherit: [../../realistic/beta_decay.yaml, ../base/sizes.yaml]
# beta decays over the same share of the budget as at paper scale (25-50M of 350M frames):
agent: {beta_decay_start: 29257, beta_decay_steps: 29257}
