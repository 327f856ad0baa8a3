# Screen 2 of issue 23 (results/screens/README.md): can the information bottleneck's claims show at the mini scale?
# In every v1 mini run the KL (per element) fell from 0.10 to ~1e-4 within the first updates at beta = 10 and at
# beta = 1; only the decay run (beta 0.01 at the start) kept it open. Here, on the candidate v2 data and the
# semi-idealized ceiling screen's encoder: AUX+IB at constant beta = 10 (the paper's text and train.sh), AUX+IB with
# the authors' YAML schedule (0.01 -> 10 log-linearly over 25M-50M of the 120M semi-idealized budget, as shares of
# the budget: 0.208 + 0.208), and No Info Bot, one seed each, val curves every 102,400 frames on 168 val episodes
# spread over the 6 val scenes. It reports the KL curves and AUX+IB - No Info Bot along the curve.
# `replicate ablate results/screens/ib.yaml`.
run_root: runs/grid/screen_ib
results: results/screens/ib
seeds: [0]
eval: {episodes: 0, curve_episodes: 168}
sets:
  - scenes.count=16
  - scenes.splits=[0.5, 0.375, 0.125]
  - data.scenes_dir=data/scenes/mini_v2
  - data.episodes_dir=data/episodes/mini_v2
  - "episodes.per_scene={train: 200, val: 84, test: 25}"
  - task.max_episode_steps=100
experiments:
  semi_idealized/aux_ib:
    config: paper_configs/mini/semi_idealized/aux_ib.yaml
    encoder: results/screens/ceiling/pretrain/semi_idealized/seed0/encoder.pt
  semi_idealized/aux_ib_yaml_beta:
    config: paper_configs/mini/semi_idealized/aux_ib.yaml
    encoder: results/screens/ceiling/pretrain/semi_idealized/seed0/encoder.pt
    sets: [agent.beta_schedule=loglinear, agent.beta_unit=budget, agent.beta_decay_start=0.2083,
           agent.beta_decay_steps=0.2083]
  semi_idealized/no_info_bot:
    config: paper_configs/mini/semi_idealized/no_info_bot.yaml
    encoder: results/screens/ceiling/pretrain/semi_idealized/seed0/encoder.pt
