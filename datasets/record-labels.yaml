# Demonstrations without a driver / label mismatch, for behaviour cloning of the three Safe-Nav modes:
# the label driver (planner: labels) drives training episodes of datasets/pointnav-safenav.yaml by the
# mode experts' own labels, with the paper's switching and the learned modes' waypoint holding (k = 15
# steps or D_wp), so every frame's inputs are those a Safe-Nav policy sees and its label is the action
# the driver takes (but where the noise acts). The experts judge views on renders (experts.views:
# rendered: the normal expert skips steps into blind or picture-swapping views, collision avoidance
# pays for them) and the normal expert searches 3-step sequences (experts.normal: search).
# driver_noise: a tenth of the actions are random (DART), so the recording also visits the states just
# off the route, where a clone's errors lead, with labels there. driver_noise_free: false reproduces
# the recording of session 10 behind policies/trained/bc-labels, whose noise could drive into walls
# (it ended 13 of the first 26 episodes); the default (true) draws noise among collision-free actions.
# Ground-truth pose + feature-count proxy for speed (the learner's inputs are the same with Nav-SLAM).
name: record-labels
dataset: data/pointnav-safenav
split: train
scenes: [train_000, train_001]
episodes_per_scene: 20
output_dir: data/record-labels
planner: labels
labels: expert
expert: {experts: {views: rendered, normal: search}}
driver_noise: 0.1
driver_noise_free: false
slam: false
workers: 2
episodes_per_job: 5
env: {max_episode_steps: 300}
