# Expert demonstrations for behaviour cloning: the Safe expert drives training episodes of
# datasets/pointnav-safenav.yaml and every frame carries each mode expert's action and the mode the
# paper's switching picks (labels: expert). Ground-truth pose + feature-count proxy for speed: the
# learner's inputs (RGB, depth, ORB feature image, waypoint) are the same as with Nav-SLAM.
# The first 5 training apartments x 10 episodes = 50 episodes (about 50 minutes on 2 cores: the Safe
# expert plans view-aware routes and renders the views it plans through); DAgger rounds add more.
name: record-expert
dataset: data/pointnav-safenav
split: train
scenes: [train_000, train_001, train_002, train_003, train_004]
episodes_per_scene: 10
output_dir: data/record-expert
planner: expert
labels: expert
slam: false
workers: 2
episodes_per_job: 5
env: {max_episode_steps: 300}
