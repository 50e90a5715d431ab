# A few minutes on a CPU: the Baseline phase (the normal mode keeps learning alone) from the shipped
# normal-mode checkpoint, on the demo dataset with ground-truth pose.
name: baseline-smoke
dataset: data/demo
init_from: policies/trained/normal/policy.pt
phases:
  - {name: normal, tasks: 6, act: [normal], learn: [normal]}
ppo: {rollout_steps: 32, minibatches: 2, epochs: 2}
env: {max_episode_steps: 60}
stack: {pose: ground_truth}
tasks_per_scene: 3
checkpoint_every: 3
