# DAgger from the behaviour-cloned modes of policies/bc-labels.yaml (the label driver's demonstrations):
# in each of 2 rounds the learner drives 20 training episodes with the paper's switching while the same
# experts that made the demonstrations (rendered views, collision avoidance that keeps the track, the
# searching normal expert) label every frame it visits; the modes are then cloned again on the
# demonstrations plus every round so far.
name: dagger-labels
dataset: data/pointnav-safenav
split: train
init_from: runs/bc-labels/policy.pt
phases:
  - name: dagger
    kind: dagger
    act: [normal, collision_avoidance, tracking_failure_avoidance]
    learn: [normal, collision_avoidance, tracking_failure_avoidance]
    imitation:
      datasets: [data/record-labels]
      epochs: 3
      rounds: 2
      episodes_per_round: 20
      expert: {experts: {views: rendered, normal: search}}
env: {max_episode_steps: 300}
stack: {pose: ground_truth}
