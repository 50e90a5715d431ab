# A few minutes on a CPU: the Safe-Nav phase (collision and tracking-failure avoidance learn, normal
# frozen) from the shipped normal-mode checkpoint, on the demo dataset with ground-truth pose.
name: safenav-smoke
dataset: data/demo
init_from: policies/trained/normal/policy.pt
phases:
  - name: modes
    tasks: 6
    act: [normal, collision_avoidance, tracking_failure_avoidance]
    learn: [collision_avoidance, tracking_failure_avoidance]
ppo: {rollout_steps: 16, minibatches: 2, epochs: 2}
env: {max_episode_steps: 60}
stack: {pose: ground_truth}
tasks_per_scene: 3
checkpoint_every: 3
