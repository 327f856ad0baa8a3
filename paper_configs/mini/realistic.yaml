# CPU twin of the realistic setting (see mini/semi_idealized.yaml for what "mini" changes).
inherit: ../realistic.yaml
sim:
  width: 64
  height: 64
scenes:
  preset: mini
  count: 12
data:
  scenes_dir: data/scenes/mini
  episodes_dir: data/episodes/mini
episodes:
  per_scene: {train: 200, val: 25, test: 25}
  generator:
    furthest_dist_limit: 10.0
