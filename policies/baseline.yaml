# Baseline: the normal mode of runs/normal keeps learning alone for the same 1000 tasks as Safe-Nav.
name: baseline
dataset: data/pointnav-safenav
split: train
max_geodesic: 5.0
init_from: runs/normal/policy.pt
phases:
  - {name: normal, tasks: 1000, act: [normal], learn: [normal]}
ppo: {rollout_steps: 256, minibatches: 4, epochs: 4}
env: {max_episode_steps: 200}
tasks_per_scene: 10
checkpoint_every: 50
