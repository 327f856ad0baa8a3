# AUX+IB+DSR, realistic, beta decayed log-linearly 0.01 -> 10 over 25-50M frames (the authors' YAML; docs/agent.md
# §7). Feeds Fig. A10 (KL and SPL; 350M frames).
inherit: aux_ib_dsr.yaml
agent: {beta_schedule: loglinear, beta_start: 0.01, beta_final: 10.0, beta_decay_start: 2.5e7, beta_decay_steps: 2.5e7}
