# Behaviour cloning of the three Safe-Nav modes on the Safe expert's labelled demonstrations
# (safenav record datasets/record-expert.yaml): each mode learns from the frames where the paper's
# switching picks it. The imitation-only policy; policies/imitation.yaml continues with DAgger.
name: bc
dataset: data/pointnav-safenav
split: train
phases:
  - name: bc
    kind: imitation
    act: [normal, collision_avoidance, tracking_failure_avoidance]
    learn: [normal, collision_avoidance, tracking_failure_avoidance]
    imitation: {datasets: [data/record-expert], epochs: 8, batch_size: 64, lr: 0.0005}
env: {max_episode_steps: 300}
stack: {pose: ground_truth}
