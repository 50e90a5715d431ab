# Learning curves (docs/policies.md, `safenav curves evaluation/curves-flat.yaml`), 2 of 4: imitation + DAgger.
# curve-imitation.yaml's networks, world, budget (60,000 environment steps) and checkpoints, with one difference:
# after round 0 (the mode experts drive) the current clone drives each round's 40 episodes, most likely action,
# and the experts label every frame it visits (flat.driver: learner; Ross et al. 2011).
name: curve-dagger
dataset: data/pointnav-safenav
split: train
policy:
  observation: {scan: {bins: 24, range_m: 3.0, texture: true}, map_rays: {count: 24, range_m: 1.0}}
phases:
  - name: flat
    kind: flat_dagger
    act: [normal, collision_avoidance]
    learn: [normal, collision_avoidance]
    imitation:
      rounds: 50
      epochs: 4
      batch_size: 256
      lr: 0.001
      val_fraction: 0.1
      augment: {flip: true}
      expert: {experts: {normal: search}}
    flat:
      scenes: 200
      episodes_per_scene: 20
      episodes_per_round: 40
      max_steps: 500
      expert_noise: 0.1
      workers: 2
      driver: learner
      lost_share: 0.1
      lost_steps: 2
      budget_steps: 60000
      checkpoint_steps: 7500
env: {max_episode_steps: 500}
stack: {pose: ground_truth}
