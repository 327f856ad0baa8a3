# AUX+IB+DSR (paper Tables 2-3): AUX+IB with the distance-scaled success reward 2.5 exp((R - d)/R); 300M frames.
inherit: aux_ib.yaml
task:
  reward: {dsr: true}
train:
  total_frames: 300000000
