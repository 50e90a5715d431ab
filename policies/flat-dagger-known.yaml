# DAgger in the flat world with experts that know only what the robot has seen: policies/flat-ppo.yaml's
# geometric modes cloned again for 5 rounds of 150 episodes (round 0 the experts, 10 % free noise; then the
# clone, most likely action), the held waypoint from A* on the seen map (flat.waypoints: seen_map), and the
# experts searching over the seen map's occupied cells within 2 m, unknown as free (flat.expert_knowledge:
# seen). Why (docs/policies.md, session 20): flat-dagger-seen.yaml's ground-truth experts turned from walls the
# camera had not seen, labels no input of the clone explains, and its clone fell to 0.19-0.23 of its flat
# goals; experts on the seen map act on what the scan shows and the nav-map rays remember.
name: flat-dagger-known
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
      rounds: 5
      epochs: 4
      batch_size: 256
      lr: 0.001
      val_fraction: 0.1
      augment: {flip: true}
      expert: {experts: {normal: search}}
    flat:
      scenes: 100
      episodes_per_scene: 20
      episodes_per_round: 150
      max_steps: 500
      expert_noise: 0.1
      workers: 2
      waypoints: seen_map
      expert_knowledge: seen
env: {max_episode_steps: 500}
stack: {pose: ground_truth}
