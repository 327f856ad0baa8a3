# CPU twin of the semi-idealized setting: same task semantics (actions, agent, success distance, reward, noise
# models), smaller images, small procedural apartments and a shorter episode distance range.
inherit: ../semi_idealized.yaml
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
