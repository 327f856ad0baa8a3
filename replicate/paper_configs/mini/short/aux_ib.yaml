# Mini AUX+IB on short episodes: the setting in which AUX+IB beats No Both (figures/README.md,
# mini_short_epochs4.png). Same agent, encoder and budget as ../aux_ib.yaml, except:
#  * episodes of 1-3 m geodesic (paper: 1-30 m) with a 50-step limit, in their own folder:
#      replicate episodes --config paper_configs/mini/short/aux_ib.yaml
#  * a constant beta = 10 from the first update (the authors' train.sh, docs/agent.md §7), and the goal updated
#    with the predicted GPS and compass as the paper's text says (agent.goal_update: gps_and_compass, §11 row 11);
#  * the aux losses as a plain mean (agent.aux_reduction: mean) and the learning rate decayed linearly over the
#    run's budget, as in ../pretrain.yaml;
#  * 4 PPO epochs per update, the authors' YAML value (docs/agent.md §5; the paper's text says 2).
# The encoder is the one of ../pretrain.yaml (1-5 m episodes): --set train.encoder_path=RUN/encoder.pt
# The variants: no_both.yaml, no_info_bot.yaml, no_aux.yaml (`replicate ablate --config-dir paper_configs/mini/short`).
inherit: ../aux_ib.yaml
data: {episodes_dir: data/episodes/mini3}
episodes: {generator: {furthest_dist_limit: 3.0}}
task: {max_episode_steps: 50}
agent:
  goal_update: gps_and_compass
  beta_schedule: constant
  beta: 10.0
  aux_reduction: mean
ppo: {lr_decay: linear, ppo_epochs: 4}
