# The paper's first phase: 500 PointGoal tasks training the normal mode alone (Nav-SLAM in the loop).
# Then policies/safenav.yaml and policies/baseline.yaml continue from runs/normal/policy.pt.
# CPU budget: tasks up to 5 m geodesic and 200 steps; for the ground-truth-pose ablation add
#   --set stack.pose=ground_truth
name: normal
dataset: data/pointnav-safenav
split: train
max_geodesic: 5.0
phases:
  - {name: normal, tasks: 500, act: [normal], learn: [normal]}
ppo: {rollout_steps: 256, minibatches: 4, epochs: 4}
env: {max_episode_steps: 200}
tasks_per_scene: 10
checkpoint_every: 50
