# Safe-Nav from imitation: the paper's PPO schedule (normal mode, then the two avoidance modes with the
# normal mode frozen, Table 1 rewards and switching) starting from the cloned modes of
# policies/imitation.yaml, with Nav-SLAM in the loop as in the evaluation. policies/safenav.yaml keeps
# the from-scratch schedule for comparison.
name: safenav-il
dataset: data/pointnav-safenav
split: train
init_from: runs/imitation/policy.pt
phases:
  - {name: normal, tasks: 100, act: [normal], learn: [normal]}
  - {name: modes, tasks: 200, act: [normal, collision_avoidance, tracking_failure_avoidance],
     learn: [collision_avoidance, tracking_failure_avoidance]}
ppo: {rollout_steps: 256, minibatches: 4, epochs: 4, lr: 0.0001}
env: {max_episode_steps: 300}
stack: {pose: slam}
tasks_per_scene: 10
checkpoint_every: 25
