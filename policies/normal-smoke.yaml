# A few minutes on a CPU: the normal mode on the demo dataset with ground-truth pose (for tests / demo).
name: normal-smoke
dataset: data/demo
phases:
  - {name: normal, tasks: 6, act: [normal], learn: [normal]}
ppo: {rollout_steps: 64, minibatches: 2, epochs: 2}
env: {max_episode_steps: 60}
stack: {pose: ground_truth}
tasks_per_scene: 3
checkpoint_every: 3
