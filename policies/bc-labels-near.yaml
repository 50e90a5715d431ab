# bc-labels-more's three modes with collision avoidance cloned again on its demonstrations plus the label
# driver's episodes from starts next to obstacles (datasets/record-labels-near.yaml): the states where the
# clones collided (median step 37, last mode collision avoidance). Only collision avoidance learns, so the
# comparison with bc-labels-more (evaluation/ca-near-val.yaml) isolates those frames; it starts from
# bc-labels-more's weights and keeps the epoch with the lowest held-out loss. Needs
# runs/bc-labels-more/policy.pt (safenav train policies/bc-labels-more.yaml) and the four recordings.
name: bc-labels-near
dataset: data/pointnav-safenav
split: train
init_from: runs/bc-labels-more/policy.pt
phases:
  - name: ca
    kind: imitation
    act: [normal, collision_avoidance, tracking_failure_avoidance]
    learn: [collision_avoidance]
    imitation:
      datasets: [data/record-labels, data/record-labels-more, data/record-labels-new, data/record-labels-near]
      epochs: 8
      batch_size: 64
      lr: 0.0005
      keep: best_val
      augment: {flip: true}
      workers: 2
env: {max_episode_steps: 300}
stack: {pose: ground_truth}
