# The odometry baseline as the paper's Datta et al. realistic numbers were obtained: "under noisy actuations but
# perfect sensing" (Table 3's footnote). The realistic setting of ./odometry.yaml with the Redwood depth noise off, in
# the VO's depth pairs, its training and the eval (docs/odometry.md §6). Table 3's clean-depth row; the claim reads
# ./odometry.yaml, the agents' own setting.
inherit: [./odometry.yaml]
sim:
  redwood: "off"
