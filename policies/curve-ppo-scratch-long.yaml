# Learning curves (docs/policies.md), beyond the common budget: curve-ppo-scratch.yaml's run continued from its
# last weights (counting on from its environment steps and seconds) to 300,000 steps, about the wall time that
# imitation takes for 60,000, a checkpoint every 30,000. Its Adam moments start again (init_from carries the
# weights, not the optimiser state). The comparison at one frame budget is at 60,000; this asks what the
# same wall time buys.
name: curve-ppo-scratch-long
dataset: data/pointnav-safenav
split: train
init_from: runs/curve-ppo-scratch/policy.pt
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
      budget_steps: 300000
      checkpoint_steps: 30000
env: {max_episode_steps: 500}
stack: {pose: ground_truth}
