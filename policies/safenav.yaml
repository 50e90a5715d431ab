# Safe-Nav: the normal mode of runs/normal frozen; the collision-avoidance and tracking-failure-avoidance
# modes learn over 1000 more tasks while the three modes switch as in Table 1 (paper "Training").
name: safenav
dataset: data/pointnav-safenav
split: train
max_geodesic: 5.0
init_from: runs/normal/policy.pt
phases:
  - name: modes
    tasks: 1000
    act: [normal, collision_avoidance, tracking_failure_avoidance]
    learn: [collision_avoidance, tracking_failure_avoidance]
ppo: {rollout_steps: 128, minibatches: 4, epochs: 4}
env: {max_episode_steps: 200}
tasks_per_scene: 10
checkpoint_every: 50
