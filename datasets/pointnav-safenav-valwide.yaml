# A second validation set whose apartments span the featureless range in order, as the test split does
# (docs/evaluation.md, "Why the val split overstates the test split"): the val split of pointnav-safenav draws
# its shares at random and came out with plain walls 0.14-0.39, where the test apartments reach 0.50, 0.69 and 0.93.
# Its own seed, so its apartments are neither pointnav-safenav's val nor its test apartments; the same generator,
# ranges and episode rules. Select on this split (evaluation/flat-valwide.yaml), report on pointnav-safenav's test.
name: pointnav-safenav-valwide
seed: 2023
output_dir: data/pointnav-safenav-valwide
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
  val: {scenes: 5, episodes_per_scene: 20, featureless_schedule: linspace}
