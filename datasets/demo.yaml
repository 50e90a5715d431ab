# Tiny dataset for `make demo` and the tests: 2 train scenes, 1 test scene, short episodes.
name: demo
seed: 0
output_dir: data/demo
scenes:
  apartment:
    size_x: [6.0, 8.0]
    size_y: [5.0, 6.5]
    rooms: [3, 4]
featureless:
  walls: [0.0, 0.6]
  floor: [0.0, 0.3]
  furniture: [0.0, 0.3]
episodes:
  min_geodesic: 1.0
  max_geodesic: 8.0
splits:
  train: {scenes: 2, episodes_per_scene: 6}
  test: {scenes: 1, episodes_per_scene: 4}
# coarse trackability maps keep `make demo` and the tests quick (the real set: 0.5 m x 12 headings)
trackability: {resolution: 1.0, headings: 8}
