# Behaviour cloning of the three Safe-Nav modes on the label driver's demonstrations
# (safenav record datasets/record-labels.yaml): the frames are the states a waypoint-holding Safe-Nav
# policy visits (plus DART noise around them), each labelled with the action the driver took there
# (rendered-view mode experts), so there is no driver / label mismatch. Compare policies/bc.yaml (the
# Safe expert's demonstrations, map-judged labels).
name: bc-labels
dataset: data/pointnav-safenav
split: train
phases:
  - name: bc
    kind: imitation
    act: [normal, collision_avoidance, tracking_failure_avoidance]
    learn: [normal, collision_avoidance, tracking_failure_avoidance]
    imitation: {datasets: [data/record-labels], epochs: 8, batch_size: 64, lr: 0.0005}
env: {max_episode_steps: 300}
stack: {pose: ground_truth}
