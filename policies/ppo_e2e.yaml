# End-to-end PPO (habitat style): RGB-D + the goal vector (from the pose source), no map or planner,
# habitat's dense reward. Run data-parallel (DD-PPO) with:
#   torchrun --nproc_per_node 2 .venv/bin/safenav train policies/ppo_e2e.yaml
name: ppo_e2e
dataset: data/pointnav-safenav
split: train
max_geodesic: 5.0
phases:
  - {name: e2e, tasks: 1500, act: [end_to_end], learn: [end_to_end]}
ppo: {rollout_steps: 256, minibatches: 4, epochs: 4, reward_scale: 1.0}
env: {max_episode_steps: 200}
tasks_per_scene: 10
checkpoint_every: 50
