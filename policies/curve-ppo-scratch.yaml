# Learning curves (docs/policies.md, `safenav curves evaluation/curves-flat.yaml`), 4 of 4: the paper's PPO
# from fresh networks. curve-imitation.yaml's networks, world, budget (60,000 environment steps) and
# checkpoints; each iteration 64 training episodes of 8 of the train stream's first 200 apartments, actions
# sampled, Table 1's rewards (the normal mode's tracking term where the flat world loses the track), then one
# PPO update per mode (policies/flat-ppo.yaml's settings). No critic warm-up: nothing to protect.
name: curve-ppo-scratch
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
      budget_steps: 60000
      checkpoint_steps: 7500
env: {max_episode_steps: 500}
stack: {pose: ground_truth}
