# DAgger in the flat world with the texture bins and a track to lose: the geometric normal and collision-
# avoidance modes of policies/flat-ppo.yaml (widened with policy.observation.scan.texture, zero weights) cloned
# again, 4 rounds, on experts that judge views by the flat texture (a step into a view whose texture share is
# under 0.15 counts as blind, as the rendered experts skip views under 150 ORB features) in a world that loses
# the track below a share of 0.1 for 2 steps (flat.lost_share; `safenav bench texture`), and the held waypoint
# from A* on the map of what the robot has seen (flat.waypoints: seen_map), as the navigation loop plans.
# Why (docs/policies.md): PPO with the texture bins (policies/flat-ppo-texture.yaml) did not learn to avoid blank
# views in 100 iterations (flat tracking failures 0.53 -> 0.47); the view-aware experts lose the track in 27 of
# 100 held-out flat episodes where view-blind ones lose it in 49, and their labels say which views to avoid.
name: flat-dagger-texture
dataset: data/pointnav-safenav
split: train
init_from: policies/trained/flat-ppo/policy.pt
policy:
  observation: {scan: {bins: 24, range_m: 3.0, texture: true}, map_rays: {count: 24, range_m: 1.0}}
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
    flat: {scenes: 40, episodes_per_scene: 20, episodes_per_round: 150, max_steps: 500, expert_noise: 0.1, workers: 2, lost_share: 0.1, lost_steps: 2, waypoints: seen_map}
env: {max_episode_steps: 500}
stack: {pose: ground_truth}
