# The label driver (see datasets/record-labels.yaml) from starts moved next to an obstacle, facing it
# within 90 deg (toolkit/episodes/near_starts.py), 30 steps an episode: the states where collision
# avoidance acts and where the clones of docs/policies.md collide (median step 37, last mode collision
# avoidance). Why: bc-labels-more's collision avoidance learnt from 1,898 frames, fitted them to 0.75 and
# held out 0.45-0.60; its demonstrations reach obstacles only along the expert's own route. Episodes 41-75
# of the four training apartments (their goals; the starts are moved), noise among collision-free actions.
name: record-labels-near
dataset: data/pointnav-safenav
split: train
scenes: [train_000, train_001, train_002, train_003]
skip_per_scene: 40
episodes_per_scene: 35
near_obstacle_starts: {gap_m: [0.03, 0.25], facing_deg: 90}
output_dir: data/record-labels-near
planner: labels
labels: expert
expert: {experts: {views: rendered, normal: search}}
driver_noise: 0.1
slam: false
workers: 2
episodes_per_job: 5
env: {max_episode_steps: 30}
