# DAgger in the flat world with the loop's waypoints: policies/flat-ppo.yaml's geometric modes cloned again for
# 4 rounds of 150 episodes (round 0 the experts, 10 % noise; then the clone, most likely action) with the held
# waypoint from A* on the map the robot has seen (flat.waypoints: seen_map), as the navigation loop plans.
# Why (docs/policies.md): with seen-map waypoints the flat experts reach 79 of 100 held-out flat goals with 5
# collisions, Flat-PPO 31 with 69: the experts' labels say how to meet a waypoint that leads into an obstacle
# the robot has not seen yet; PPO with the same waypoints (flat-ppo-seen) learnt it slowly (31 -> 38 goals).
name: flat-dagger-seen
dataset: data/pointnav-safenav
split: train
init_from: policies/trained/flat-ppo/policy.pt
policy:
  observation: {scan: {bins: 24, range_m: 3.0}, map_rays: {count: 24, range_m: 1.0}}
phases:
  - name: flat
    kind: flat_dagger
    act: [normal, collision_avoidance, tracking_failure_avoidance]
    learn: [normal, collision_avoidance]
    imitation:
      rounds: 4
      epochs: 4
      batch_size: 256
      lr: 0.001
      val_fraction: 0.1
      augment: {flip: true}
      expert: {experts: {normal: search}}
    flat: {scenes: 40, episodes_per_scene: 20, episodes_per_round: 150, max_steps: 500, expert_noise: 0.1, workers: 2, waypoints: seen_map}
env: {max_episode_steps: 500}
stack: {pose: ground_truth}
