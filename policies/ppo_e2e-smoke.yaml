# A minute on a CPU: the end-to-end PPO baseline on the demo dataset (tests; DD-PPO with torchrun).
name: ppo_e2e-smoke
dataset: data/demo
phases:
  - {name: e2e, tasks: 4, act: [end_to_end], learn: [end_to_end]}
policy: {observation: {size: [60, 80]}}
ppo: {rollout_steps: 32, minibatches: 2, epochs: 2, reward_scale: 1.0}
env: {max_episode_steps: 30}
stack: {pose: ground_truth}
tasks_per_scene: 2
checkpoint_every: 2
