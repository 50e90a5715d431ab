# bc-labels-more with a collision-avoidance mode that may also move backwards (policy.collision_avoidance_backward,
# not in the paper: its collision avoidance has forward and the two turns, and a turn also moves 5 cm forward,
# so facing a wall it cannot leave it; the mode's expert asked for "backward" in 148 of the 680
# near-obstacle frames of datasets/record-labels-near.yaml, which the three-action mode had to drop). Only
# collision avoidance learns, starting from bc-labels-more's weights (the new action's output row fresh,
# the other rows and the trunk kept), on the same four recordings as bc-labels-near, so the comparison with
# it isolates the action. Needs runs/bc-labels-more/policy.pt (or policies/trained/bc-labels-more/policy.pt)
# and the four recordings (policies/trained/README.md).
name: bc-ca-backward
dataset: data/pointnav-safenav
split: train
init_from: policies/trained/bc-labels-more/policy.pt
policy: {collision_avoidance_backward: true}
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
