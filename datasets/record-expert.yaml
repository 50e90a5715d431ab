# Expert demonstrations for behaviour cloning: the Safe expert drives training episodes of
# datasets/pointnav-safenav.yaml and every frame carries each mode expert's action and the mode the
# paper's switching picks (labels: expert). Ground-truth pose + feature-count proxy for speed: the
# learner's inputs (RGB, depth, ORB feature image, waypoint) are the same as with Nav-SLAM.
name: record-expert
dataset: data/pointnav-safenav
split: train
episodes_per_scene: 10  # 20 training apartments x 10 = 200 episodes
output_dir: data/record-expert
planner: expert
labels: expert
slam: false
workers: 2
episodes_per_job: 5
env: {max_episode_steps: 300}
