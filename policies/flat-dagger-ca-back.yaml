# policies/flat-dagger.yaml with the <move backwards> action in collision avoidance (collision_avoidance_backward,
# not in the paper) and longer cloning (10 epochs a round, 5 rounds). Why: at the flat clone's collisions the
# normal expert asked for "backward" (every forward or turning step would touch), a label neither learning mode
# could take, so those frames were dropped; collision avoidance with backward can learn to leave a wall it faces.
# Its cloning still underfitted after 4 epochs a round (training accuracy = held-out accuracy, still rising).
name: flat-dagger-ca-back
dataset: data/pointnav-safenav
split: train
init_from: policies/trained/bc-labels-more/policy.pt
policy:
  observation: {scan: {bins: 24, range_m: 3.0}, map_rays: {count: 24, range_m: 1.0}}
  collision_avoidance_backward: true
phases:
  - name: flat
    kind: flat_dagger
    act: [normal, collision_avoidance, tracking_failure_avoidance]
    learn: [normal, collision_avoidance]
    imitation:
      rounds: 5
      epochs: 10
      batch_size: 256
      lr: 0.001
      val_fraction: 0.1
      augment: {flip: true}
      expert: {experts: {normal: search}}
    flat: {scenes: 40, episodes_per_scene: 20, episodes_per_round: 150, max_steps: 500, expert_noise: 0.1, workers: 2}
env: {max_episode_steps: 500}
stack: {pose: ground_truth}
