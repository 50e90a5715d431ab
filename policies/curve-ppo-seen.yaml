# Learning curves (docs/policies.md, `safenav curves evaluation/curves-flat-seen.yaml`): curve-ppo-scratch.yaml
# with the held waypoint from A* on the map the robot has seen (flat.waypoints: seen_map), as the navigation loop
# plans, instead of the ground-truth path, to 240,000 environment steps, a checkpoint every 30,000. Why: the four
# curve runs trained on ground-truth-path waypoints fall from SR ~0.55 to ~0.15 when the loop's waypoints drive
# them; this asks what the same PPO learns in the world the loop presents.
name: curve-ppo-seen
dataset: data/pointnav-safenav
split: train
policy:
  observation: {scan: {bins: 24, range_m: 3.0, texture: true}, map_rays: {count: 24, range_m: 1.0}}
ppo: {lr: 0.0002, epochs: 4, minibatches: 8}
phases:
  - name: ppo
    kind: flat_ppo
    act: [normal, collision_avoidance]
    learn: [normal, collision_avoidance]
    flat:
      scenes: 200
      episodes_per_scene: 20
      episodes_per_round: 64
      scenes_per_round: 8
      max_steps: 500
      workers: 2
      iterations: 1000
      value_warmup: 0
      lost_share: 0.1
      lost_steps: 2
      budget_steps: 240000
      checkpoint_steps: 30000
      waypoints: seen_map
env: {max_episode_steps: 500}
stack: {pose: ground_truth}
