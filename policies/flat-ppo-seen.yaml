# policies/flat-ppo.yaml continued for 60 more iterations with the held waypoint from A* on the map of what
# the robot has seen (flat.waypoints: seen_map: occupied where its rays hit, free where they crossed, unknown at
# cost 2, inflated by the radius + 0.05 m), as the navigation loop plans on its own map, instead of the
# ground-truth path. Why (docs/policies.md): on 100 held-out flat episodes Flat-PPO reaches 79 goals with
# ground-truth-path waypoints and 31 with seen-map ones (69 collisions): it learnt to follow waypoints that
# never lead into an obstacle, and the loop's waypoints can.
name: flat-ppo-seen
dataset: data/pointnav-safenav
split: train
init_from: policies/trained/flat-ppo/policy.pt
policy:
  observation: {scan: {bins: 24, range_m: 3.0}, map_rays: {count: 24, range_m: 1.0}}
ppo: {lr: 0.0002, epochs: 4, minibatches: 8}
phases:
  - name: ppo
    kind: flat_ppo
    act: [normal, collision_avoidance, tracking_failure_avoidance]
    learn: [normal, collision_avoidance]
    flat:
      scenes: 200
      episodes_per_scene: 20
      episodes_per_round: 64
      scenes_per_round: 8
      max_steps: 500
      workers: 2
      iterations: 60
      value_warmup: 2
      waypoints: seen_map
env: {max_episode_steps: 500}
stack: {pose: ground_truth}
