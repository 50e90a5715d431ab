# policies/flat-ppo.yaml with one change: a waypoint's end does not end the mode's trajectory
# (flat.through_waypoints; the paper makes each waypoint an episode). The critic then values the rest of the
# episode, and a collision costs every step of progress it cuts short, not only the waypoint's 20.
# Why (docs/policies.md): under the paper's episodes a segment that ends beside a wall, heading into it,
# is as good as any other that reaches its waypoint; the side collisions follow in the next segment.
# The returns then reach ~70 (scaled) instead of ~2: the critic fits them without value clipping (whose 0.2 per
# update would take hundreds of updates to get there) and for 10 iterations before the actors move.
name: flat-ppo-through
dataset: data/pointnav-safenav
split: train
init_from: policies/trained/flat-dagger/policy.pt
policy:
  observation: {scan: {bins: 24, range_m: 3.0}, map_rays: {count: 24, range_m: 1.0}}
ppo: {lr: 0.0002, epochs: 4, minibatches: 8, clip_value_loss: false}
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
      iterations: 100
      value_warmup: 10
      through_waypoints: true
env: {max_episode_steps: 500}
stack: {pose: ground_truth}
