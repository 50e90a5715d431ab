# policies/flat-ppo.yaml continued for 100 more iterations with two additions: the geometric modes also read
# how textured their view is per scan bin (policy.observation.scan.texture: the frame's ORB keypoints with depth
# per bin's columns in the navigation loop; in the flat world the share of the bin's rays whose first surface
# seen, or the floor before it, is textured), and the flat world loses the track when the view's texture share
# stays below 0.1 for 2 steps (flat.lost_share), which pays the normal reward's tracking-failure term (Table 1)
# and ends the episode. The texture layers start at zero weight (the networks act as flat-ppo's until PPO moves
# them). Why (docs/policies.md): Flat-PPO's failures on val are mostly tracking failures: the geometric normal
# mode cannot see that a view is blank. The 0.1: `safenav bench texture` on training apartments, where views
# with a flat share under 0.1 had a median of 0 ORB features with depth (0.2-0.3: 1000).
name: flat-ppo-texture
dataset: data/pointnav-safenav
split: train
init_from: policies/trained/flat-ppo/policy.pt
policy:
  observation: {scan: {bins: 24, range_m: 3.0, texture: true}, map_rays: {count: 24, range_m: 1.0}}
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
      value_warmup: 2
      lost_share: 0.1
      lost_steps: 2
env: {max_episode_steps: 500}
stack: {pose: ground_truth}
