# The control for bc-rays (policies/bc-rays.yaml): the same fine-tuning of bc-labels-more's normal and
# collision-avoidance modes on the same two recordings, epochs and seed, without the nav-map rays. What
# bc-rays gains over bc-refit is the rays'; what both gain over bc-labels-more is the fine-tuning's (new
# recordings, near-obstacle starts). Needs the recordings of policies/bc-rays.yaml.
name: bc-refit
dataset: data/pointnav-safenav
split: train
init_from: policies/trained/bc-labels-more/policy.pt
phases:
  - name: bc
    kind: imitation
    act: [normal, collision_avoidance, tracking_failure_avoidance]
    learn: [normal, collision_avoidance]
    imitation:
      datasets: [data/record-labels, data/record-labels-near]
      epochs: 4
      batch_size: 64
      lr: 0.0005
      keep: best_val
      augment: {flip: true, brightness: 0.2, contrast: 0.2}
      workers: 2
env: {max_episode_steps: 300}
stack: {pose: ground_truth}
