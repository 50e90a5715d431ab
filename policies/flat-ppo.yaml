# The paper's PPO (Table 1's rewards and switching) for the geometric normal and collision-avoidance modes of
# policies/flat-dagger.yaml, in the simulator without a renderer (toolkit/flat/ppo.py): each iteration the
# networks drive 64 training episodes of 8 generated apartments (of the dataset's train stream's first 200),
# sampling their actions; then each mode takes one PPO update on its own steps. The first 3 iterations fit
# only the critics (cloning leaves them untrained). Tracking-failure avoidance keeps its image network.
# Why (not in the paper's setting; docs/policies.md): DAgger's clones still collide in a third of the flat
# world's episodes, at the sides, where the experts' labels ("backward") are no action of the mode; PPO learns
# from the outcomes of the clone's own actions, at about 1 ms a step instead of the rendered trainer's 150.
name: flat-ppo
dataset: data/pointnav-safenav
split: train
init_from: policies/trained/flat-dagger/policy.pt
policy:
  observation: {scan: {bins: 24, range_m: 3.0}, map_rays: {count: 24, range_m: 1.0}}
ppo: {lr: 0.0002, epochs: 4, minibatches: 8}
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
      value_warmup: 3
env: {max_episode_steps: 500}
stack: {pose: ground_truth}
