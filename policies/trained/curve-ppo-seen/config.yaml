name: curve-ppo-seen
dataset: data/pointnav-safenav
split: train
max_geodesic: null
runs_dir: runs
seed: 0
init_from: null
init_modes: {}
phases:
- name: ppo
  kind: flat_ppo
  tasks: 0
  act:
  - normal
  - collision_avoidance
  learn:
  - normal
  - collision_avoidance
  imitation:
    datasets: []
    epochs: 8
    batch_size: 64
    lr: 0.0005
    weight_decay: 0.0001
    val_fraction: 0.15
    max_frames: null
    targets: mode_experts
    keep: last
    collision_frames_m: null
    augment:
      flip: false
      brightness: 0.0
      contrast: 0.0
    seed: 0
    rounds: 0
    episodes_per_round: 20
    workers: 2
    expert: {}
  flat:
    scenes: 200
    episodes_per_scene: 20
    episodes_per_round: 64
    max_steps: 500
    expert_noise: 0.1
    workers: 2
    waypoints: seen_map
    expert_knowledge: world
    lost_share: 0.1
    lost_steps: 2
    iterations: 1000
    scenes_per_round: 8
    through_waypoints: false
    value_warmup: 0
    driver: learner
    budget_steps: 240000
    checkpoint_steps: 30000
policy:
  modes:
  - normal
  - collision_avoidance
  - tracking_failure_avoidance
  observation:
    size:
    - 120
    - 160
    map_rays:
      count: 24
      range_m: 1.0
      modes:
      - normal
      - collision_avoidance
    scan:
      bins: 24
      range_m: 3.0
      min_height: 0.05
      modes:
      - normal
      - collision_avoidance
      texture: true
      texture_full: 10
  network:
    width: 0.125
    pool:
    - 2
    - 2
    nonspatial_dim: 64
    hidden:
    - 256
    - 128
  switch:
    th_depth: 0.3
    d_depth: 2
    th_points: 280
    d_points: 2
  rewards:
    r_wp: 20.0
    d_wp: 0.2
    w1: 50.0
    w2: 1.0
    r_co: 20.0
    r_tf: 20.0
    w3: 50.0
    w4: 60.0
    depth_clip: 5.0
    w5: 0.1
    feature_clip: 6.0
    d_back: 3
    r_back: 5.0
  k: 15
  far: 10.0
  collision_avoidance_backward: false
ppo:
  lr: 0.0002
  gamma: 0.99
  gae_lambda: 0.95
  clip: 0.2
  epochs: 4
  minibatches: 8
  rollout_steps: 128
  value_coef: 0.5
  entropy_coef: 0.01
  max_grad_norm: 0.5
  reward_scale: 0.1
  clip_value_loss: true
  normalize_advantages: true
env:
  robot:
    radius: 0.18
    height: 0.55
    v_max: 0.2
    v_min: 0.1
    omega_deg: 12.0
    action_duration: 0.5
    camera:
      width: 640
      height: 480
      hfov_deg: 57.0
      mount_height: 0.45
      mount_forward: 0.15
      near: 0.1
      far: 10.0
  action_mode: discrete
  max_episode_steps: 500
  sim_backend: physx_cpu
  render_backend: cpu
  shader: minimal
  reward_mode: dense
  success_reward: 2.5
  slack_reward: -0.01
  collision_reward: -1.0
stack:
  pose: ground_truth
  slam:
    backend: navslam
    orbslam3_vocabulary: null
    orbslam3_map_every: 2
    orb:
      n_features: 1000
      scale_factor: 1.2
      n_levels: 8
      ini_fast: 20
      min_fast: 7
      cell_px: 40
      low_texture: everywhere
    tracking:
      min_depth: 0.1
      virtual_baseline: 0.6
      max_depth: 10.0
      init_min_features: 300
      min_inliers: 30
      lost_after: 3
      relocalization_inliers: 50
      motion_radius_px: 7.0
      local_radius_px: 4.0
      local_keyframes: 10
      match_ratio: 0.8
      vo_points: true
      new_map_after: 3
      bridge_with_prior: true
      max_jump_m: 0.15
      max_jump_deg: 20.0
      pnp: colmap
    keyframes:
      max_frames: 8
      ref_ratio: 0.6
      min_tracked: 15
      min_visible_ratio: 0.7
      max_new_points: 1000
      max_point_depth: 10.0
      close_depth: 3.2
      culling: true
      culling_redundancy: 0.9
      culling_observers: 3
    ba:
      window: 6
      iterations: 5
      pixel_sigma: 1.0
      enabled: true
      every: 1
      worker: inline
    loop:
      enabled: true
      min_keyframe_gap: 10
      min_score: 0.05
      min_inliers: 40
      gate_matches: 0
      max_drift_ratio: 0.1
      vocabulary: null
      global_ba_iterations: 10
    navmap:
      enabled: true
      resolution: 0.05
      band:
      - 0.3
      - 1.2
      camera_height: 0.45
      max_range: 4.0
      pixel_stride: 4
      size_m: 40.0
      worker: inline
  waypoint_distance: 0.6
  inflation_margin: 0.05
  unknown_cost: 2.0
  clearance_cost: 0.0
  clearance_band: 0.3
  blank_cost: 0.0
  blank_radius: 0.3
  blank_ahead: 0.0
  map_every: 4
  proxy_min_features: 50
  proxy_frames: 3
  odometry: true
tasks_per_scene: 10
envs: 1
workers: 1
checkpoint_every: 50
curves_every: 10
torch_threads: 2
