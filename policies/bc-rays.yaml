# bc-labels-more's three modes with a memory of the sides (observation.map_rays, not in the paper): 24 range
# rays on the robot's own nav map, read by the normal and collision-avoidance networks. Why: of Safe-Nav-IL's
# 66 test collisions, 47 hit an obstacle outside the 57 deg view and 53 an obstacle that had been in view
# a median of 8 steps before (docs/policies.md, session 17). Starts from bc-labels-more's weights (the rays layer is new,
# the first actor / critic layers widen by zero columns: it acts as bc-labels-more until the rays are learnt)
# and fine-tunes the two modes on the label driver's demonstrations, the rays rebuilt from the recorded depth
# and poses (toolkit/record/map_replay.py). Tracking-failure avoidance keeps its weights.
# Needs the recordings (safenav record datasets/record-labels.yaml and record-labels-near.yaml; the train
# split's train_000-003). record-labels-new (bc-labels-more's third recording) is left out to fit one session.
name: bc-rays
dataset: data/pointnav-safenav
split: train
init_from: policies/trained/bc-labels-more/policy.pt
policy:
  observation: {map_rays: {count: 24, range_m: 1.0}}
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
