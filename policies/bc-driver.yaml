# Behaviour cloning of the Safe expert itself: each mode learns the Safe expert's action (its view-aware
# route) on the frames of datasets/record-expert.yaml where the paper's switching picks that mode
# (imitation.targets: driver; frames where it backs up are left out of the normal and
# collision-avoidance modes, which cannot). policies/bc.yaml clones the mode experts instead (the
# normal mode follows the held waypoint, as in the paper). evaluation/policies-val.yaml picks one.
name: bc-driver
dataset: data/pointnav-safenav
split: train
phases:
  - name: bc
    kind: imitation
    act: [normal, collision_avoidance, tracking_failure_avoidance]
    learn: [normal, collision_avoidance, tracking_failure_avoidance]
    imitation: {datasets: [data/record-expert], epochs: 8, batch_size: 64, lr: 0.0005, targets: driver}
env: {max_episode_steps: 300}
stack: {pose: ground_truth}
