# The real-sized set: 20 training apartments, 5 validation and 5 test apartments that span
# feature-rich to largely featureless surfaces (like the paper's five Gibson test scenes).
name: pointnav-safenav
seed: 2022
output_dir: data/pointnav-safenav
robot:
  radius: 0.18
  height: 0.55
scenes:
  apartment:
    size_x: [8.0, 14.0]
    size_y: [6.0, 10.0]
    rooms: [4, 7]
    corridor_prob: 0.5
  furniture:
    density: 0.18
featureless:
  walls: [0.0, 0.9]
  floor: [0.0, 0.7]
  furniture: [0.0, 0.6]
episodes:
  min_geodesic: 1.0
  max_geodesic: 30.0
  min_ratio: 1.1
  goal_radius: 0.2
splits:
  train: {scenes: 20, episodes_per_scene: 75}
  val: {scenes: 5, episodes_per_scene: 20}
  test: {scenes: 5, episodes_per_scene: 20, featureless_schedule: linspace}
