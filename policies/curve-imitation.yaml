# Learning curves (docs/policies.md, `safenav curves evaluation/curves-flat.yaml`), 1 of 4: imitation only.
# The normal and collision-avoidance modes read the 24-bin range scan with its texture bins and the 24 nav-map
# rays, and learn in the flat world that loses the track when the view's texture share stays below 0.1 for 2
# steps. Every round the mode experts drive 40 training episodes (10 % collision-free noise) and both modes are
# cloned again on every frame so far: behaviour cloning on more and more demonstrations, until the run has driven
# 60,000 environment steps (flat.budget_steps, the same for all four runs); a checkpoint is kept every 7,500.
# curve-dagger.yaml differs only in who drives after round 0; curve-ppo.yaml continues this run's 30,000-step
# checkpoint with the paper's PPO; curve-ppo-scratch.yaml is the paper's PPO from fresh networks.
name: curve-imitation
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
      driver: experts
      lost_share: 0.1
      lost_steps: 2
      budget_steps: 60000
      checkpoint_steps: 7500
env: {max_episode_steps: 500}
stack: {pose: ground_truth}
