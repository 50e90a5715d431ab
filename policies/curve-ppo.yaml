# Learning curves (docs/policies.md, `safenav curves evaluation/curves-flat.yaml`), 3 of 4: imitation + PPO.
# curve-imitation.yaml's checkpoint at 30,000 environment steps (train that run first), continued with the
# paper's PPO as curve-ppo-scratch.yaml drives it, the first 2 iterations fitting only the critics (imitation
# leaves them untrained), until the same budget: 60,000 steps counted from the start of the imitation.
name: curve-ppo
dataset: data/pointnav-safenav
split: train
init_from: runs/curve-imitation/checkpoints/steps-000030000.pt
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
      value_warmup: 2
      lost_share: 0.1
      lost_steps: 2
      budget_steps: 60000
      checkpoint_steps: 7500
env: {max_episode_steps: 500}
stack: {pose: ground_truth}
