# Behaviour cloning of the three Safe-Nav modes on the Safe expert's labelled demonstrations
# (safenav record datasets/record-expert.yaml), then DAgger: the learner drives training episodes with
# the paper's switching while the experts label what it sees, and the modes are cloned again on all of it.
# policies/safenav-il.yaml continues from here with the paper's PPO schedule.
name: imitation
dataset: data/pointnav-safenav
split: train
phases:
  - name: bc
    kind: imitation
    act: [normal, collision_avoidance, tracking_failure_avoidance]
    learn: [normal, collision_avoidance, tracking_failure_avoidance]
    imitation: {datasets: [data/record-expert], epochs: 8, batch_size: 64, lr: 0.0005}
  - name: dagger
    kind: dagger
    act: [normal, collision_avoidance, tracking_failure_avoidance]
    learn: [normal, collision_avoidance, tracking_failure_avoidance]
    imitation: {datasets: [data/record-expert], epochs: 3, rounds: 2, episodes_per_round: 20}
env: {max_episode_steps: 300}
stack: {pose: ground_truth}
