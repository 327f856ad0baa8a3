# The agent and training switches every experiment shares, at paper scale and in the mini twins alike
# (docs/agent.md §13 says why each was chosen; the other value of each stays a switch, docs/agent.md §11):
agent:
  encoder: pretrained             # frozen, from a pretrain run's encoder.pt (train.encoder_path)
  use_aux: true
  use_ib: true
  privileged: gps_compass         # §11 row 10: the IB sees the goal in the agent's frame (the paper's text)
  goal_update: gps_and_compass    # §11 row 11: the goal re-expressed by predicted GPS and compass (the paper's text)
  aux_reduction: mean             # §11 row 7: aux losses as a plain mean over all steps (the paper's Sec. 4 sum, scaled)
  beta_schedule: constant         # §11 row 5: constant beta = 10 (the paper's text and the authors' train.sh)
  beta: 10.0
ppo:
  ppo_epochs: 4                   # §11 row 2: the authors' YAML (the paper's text: 2)
  lr_decay: linear                # docs/agent.md §13: lr decays linearly to 0 over the run's frame budget
