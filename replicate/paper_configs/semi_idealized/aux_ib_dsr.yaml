# AUX+IB+DSR: AUX+IB with the distance-scaled success reward 2.5 exp((R - d)/R) (docs/agent.md §6). Feeds Table 2
# rows 3-4 (AUX+IB at this budget: --set task.reward.dsr=false), Fig. 4 left (KL, beta = 10), Figs. A3, A4, A6 (300M).
inherit: aux_ib.yaml
task: {reward: {dsr: true}}
train: {total_frames: 300000000}
