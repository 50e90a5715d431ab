# The normal and collision-avoidance modes read geometry instead of pixels (policy.observation.scan: a
# 24-bin range scan from the depth image, and 24 nav-map rays around the body), and learn by DAgger in the
# simulator without a renderer (toolkit/flat): round 0 the mode experts drive 150 training episodes with 10 %
# collision-free noise; every later round the clone drives 150 more, most likely action, and the experts label
# every frame it visits; after each round both modes are cloned again on all frames so far. 40 training
# apartments of the dataset's train stream (its 4 rendered ones and 36 more, generated without rendering).
# Tracking-failure avoidance keeps bc-labels-more's image network (the flat world has no views to lose).
# Why (not in the paper; docs/policies.md): the pixel clones reach 0.07 on the test split, colliding in two runs
# of three, from 15,840 rendered frames of 4 apartments, their errors compounding where no demonstration went;
# rendered recording labels about 3 frames a second, this about 150 (one process).
name: flat-dagger
dataset: data/pointnav-safenav
split: train
init_from: policies/trained/bc-labels-more/policy.pt
policy:
  observation: {scan: {bins: 24, range_m: 3.0}, map_rays: {count: 24, range_m: 1.0}}
phases:
  - name: flat
    kind: flat_dagger
    act: [normal, collision_avoidance, tracking_failure_avoidance]
    learn: [normal, collision_avoidance]
    imitation:
      rounds: 6
      epochs: 4
      batch_size: 256
      lr: 0.001
      val_fraction: 0.1
      augment: {flip: true}
      expert: {experts: {normal: search}}
    flat: {scenes: 40, episodes_per_scene: 20, episodes_per_round: 150, max_steps: 500, expert_noise: 0.1, workers: 2}
env: {max_episode_steps: 500}
stack: {pose: ground_truth}
