# Safe-Nav fine-tuned with Nav-SLAM in the loop: the shipped Safe-Nav (trained with ground-truth pose and
# the feature-count proxy) keeps its frozen normal mode while the collision-avoidance and tracking-
# failure-avoidance modes learn on from real tracking failures (Nav-SLAM LOST), its pose and its map.
name: safenav-slam
dataset: data/pointnav-safenav
split: train
seed: 1  # other tasks than the ground-truth run drew first
max_geodesic: 5.0
init_from: policies/trained/safenav/policy.pt
phases:
  - name: modes-slam
    tasks: 900
    act: [normal, collision_avoidance, tracking_failure_avoidance]
    learn: [collision_avoidance, tracking_failure_avoidance]
ppo: {rollout_steps: 128, minibatches: 4, epochs: 4}
env: {max_episode_steps: 200}
stack: {pose: slam}
tasks_per_scene: 10
checkpoint_every: 25
