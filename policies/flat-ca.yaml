# Collision avoidance learnt in the flat simulator, the normal and tracking-failure-avoidance modes the pixel
# networks of bc-labels-more. Why (val, evaluation/flat-val.yaml, 50 paired runs): the flat clone of both
# geometric modes (policies/flat-dagger.yaml) collided less (CR 0.50 vs 0.70, p = 0.052) but lost the track
# far more often (TFR 0.26 vs 0.04, p = 0.003): its normal mode, which reads no image, drives into
# featureless views that bc-labels-more's normal mode (cloned from experts that judge rendered views) avoids.
# Most of bc-labels-more's collisions end in collision avoidance. So: only collision avoidance reads geometry
# (scan + nav-map rays), starting from flat-dagger's, and is cloned again by DAgger in the flat world, where
# the normal mode, which reads images, is driven by its expert.
name: flat-ca
dataset: data/pointnav-safenav
split: train
init_from: policies/trained/bc-labels-more/policy.pt
init_modes: {collision_avoidance: policies/trained/flat-dagger/policy.pt}
policy:
  observation:
    scan: {bins: 24, range_m: 3.0, modes: [collision_avoidance]}
    map_rays: {count: 24, range_m: 1.0, modes: [collision_avoidance]}
phases:
  - name: flat
    kind: flat_dagger
    act: [normal, collision_avoidance, tracking_failure_avoidance]
    learn: [collision_avoidance]
    imitation:
      rounds: 3
      epochs: 10
      batch_size: 256
      lr: 0.0005
      val_fraction: 0.1
      augment: {flip: true}
      expert: {experts: {normal: search}}
    flat: {scenes: 40, episodes_per_scene: 20, episodes_per_round: 150, max_steps: 500, expert_noise: 0.1, workers: 2}
env: {max_episode_steps: 500}
stack: {pose: ground_truth}
