# More demonstrations of the label driver (see datasets/record-labels.yaml for what the driver and the
# labels are): episodes 21-40 of the apartments record-labels recorded (skip_per_scene: 20), with the
# noise drawn among collision-free actions (driver_noise_free, the default), so no noise action ends an
# episode on a wall. policies/bc-labels-more.yaml clones both recordings together.
name: record-labels-more
dataset: data/pointnav-safenav
split: train
scenes: [train_000, train_001]
skip_per_scene: 20
episodes_per_scene: 20
output_dir: data/record-labels-more
planner: labels
labels: expert
expert: {experts: {views: rendered, normal: search}}
driver_noise: 0.1
slam: false
workers: 2
episodes_per_job: 5
env: {max_episode_steps: 300}
