# The label driver's demonstrations (see datasets/record-labels.yaml) on the first 10 episodes of two
# more training apartments, train_002 and train_003, so that behaviour cloning sees four apartments instead of two; noise among
# collision-free actions (driver_noise_free, the default). policies/bc-labels-more.yaml clones it.
name: record-labels-new
dataset: data/pointnav-safenav
split: train
scenes: [train_002, train_003]
episodes_per_scene: 10
output_dir: data/record-labels-new
planner: labels
labels: expert
expert: {experts: {views: rendered, normal: search}}
driver_noise: 0.1
slam: false
workers: 2
episodes_per_job: 5
env: {max_episode_steps: 300}
