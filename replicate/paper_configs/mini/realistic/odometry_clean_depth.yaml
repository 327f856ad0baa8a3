# Mini twin of ../../realistic/odometry_clean_depth.yaml (the mini odometry baseline, ./odometry.yaml, with clean depth).
inherit: [../../realistic/odometry_clean_depth.yaml, ./odometry.yaml]
sim:
  redwood: "off"
