# Behaviour cloning of the three Safe-Nav modes (as policies/bc-labels.yaml) on more of the label
# driver's demonstrations: record-labels (train_000-001, episodes 1-20), record-labels-more (the same
# apartments, episodes 21-40) and record-labels-new (train_002-003, episodes 1-10), with training
# batches mirrored left-right (turns swapped, o_angle negated) and RGB brightness / contrast jitter,
# and per mode the epoch with the lowest held-out loss. Why: bc-labels' normal mode fits its 3,416
# frames (0.89) and generalises worse (0.78 held out, falling after epoch 4), and its collision
# avoidance learnt from 283 frames: data and invariances, not the aggregation scheme (DAgger did not help).
name: bc-labels-more
dataset: data/pointnav-safenav
split: train
phases:
  - name: bc
    kind: imitation
    act: [normal, collision_avoidance, tracking_failure_avoidance]
    learn: [normal, collision_avoidance, tracking_failure_avoidance]
    imitation:
      datasets: [data/record-labels, data/record-labels-more, data/record-labels-new]
      epochs: 6
      batch_size: 64
      lr: 0.0005
      keep: best_val
      augment: {flip: true, brightness: 0.2, contrast: 0.2}
env: {max_episode_steps: 300}
stack: {pose: ground_truth}
