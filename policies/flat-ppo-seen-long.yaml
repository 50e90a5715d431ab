# policies/flat-ppo-seen.yaml continued with four times its batch for 70 more iterations (~1.6M steps against
# its 313k), seen-map waypoints as the loop plans. Why (docs/policies.md, session 20): with seen-map waypoints
# DAgger on experts that know only the seen map (flat-dagger-known.yaml) reached 30 of the 100 held-out flat
# goals, no more than Flat-PPO (31), and Flat-PPO-seen's success was still rising (0.29 -> 0.37 over 60
# iterations of 64 episodes) when it stopped.
name: flat-ppo-seen-long
dataset: data/pointnav-safenav
split: train
init_from: policies/trained/flat-ppo-seen/policy.pt
policy:
  observation: {scan: {bins: 24, range_m: 3.0}, map_rays: {count: 24, range_m: 1.0}}
ppo: {lr: 0.0002, epochs: 4, minibatches: 16}
phases:
  - name: ppo
    kind: flat_ppo
    act: [normal, collision_avoidance, tracking_failure_avoidance]
    learn: [normal, collision_avoidance]
    flat:
      scenes: 200
      episodes_per_scene: 20
      episodes_per_round: 256
      scenes_per_round: 32
      max_steps: 500
      workers: 2
      iterations: 70
      value_warmup: 2
      waypoints: seen_map
env: {max_episode_steps: 500}
stack: {pose: ground_truth}
