# Mini AUX+IB on short episodes: the setting in which AUX+IB beats No Both in issue 3 (figures/README.md,
# mini_short_epochs4.png; earlier: mini_sequential_15min.png and mini_short_seeds.png). Same agent, encoder and
# budget as ../aux_ib.yaml, except:
#  * episodes of 1-3 m geodesic (paper: 1-30 m) with a 50-step limit, in their own folder:
#      replicate episodes --config paper_configs/mini/short/aux_ib.yaml
#  * the paper's train.sh bottleneck: a constant beta = 10 from the first update (paper.md §7), and the goal
#    updated with the predicted GPS and compass as the paper's text says (agent.goal_update: pose, §11 row 11);
#  * the aux losses as a plain mean (agent.aux_reduction: mean; the 20 % subsample only adds noise at 512 frames
#    per update) and the learning rate decayed linearly over the run's budget, as in ../pretrain.yaml;
#  * 4 PPO epochs per update, the authors' YAML value (paper.md §5; the paper's text says 2): every rollout feeds
#    the aux heads twice as many gradient steps; the update time per rollout doubles (0.18 -> 0.37 s).
# The encoder is the one of ../pretrain.yaml (1-5 m episodes): --set train.encoder_path=RUN/encoder.pt
# Measured (2-core CPU, 15 min each, one run at a time; fresh 500-episode val set; figures/mini_short_epochs4.png):
# val Success 0.340 / 0.296 / 0.280 / 0.318 over seeds 0-3, No Both 0.154 / 0.184 / 0.214 / 0.174; paired
# (`replicate compare`) +0.186 / +0.112 / +0.066 / +0.144, each outside its 95 % CI. With 2 PPO epochs
# (figures/mini_short_seeds.png) the same pairs gave 0.214 / 0.264 / 0.234 / 0.158 against 0.192 / 0.190 / 0.194 /
# 0.130 (+0.041 on average). At 96x96 depth (2 epochs; a 3x3 backbone map, encoder re-pretrained at 96x96: val
# 0.79 in 30 min) AUX+IB 0.186 vs No Both 0.166.
# The variants: no_both.yaml, no_info_bot.yaml, no_aux.yaml (`replicate ablate --config-dir paper_configs/mini/short`).
inherit: ../aux_ib.yaml
data: {episodes_dir: data/episodes/mini3}
episodes: {generator: {furthest_dist_limit: 3.0}}
task: {max_episode_steps: 50}
agent:
  goal_update: pose
  beta_schedule: constant
  beta: 10.0
  aux_reduction: mean
ppo: {lr_decay: linear, ppo_epochs: 4}
