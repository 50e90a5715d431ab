# DAgger from the behaviour-cloned modes of policies/bc.yaml: in each of 2 rounds (`rounds` takes more;
# one session had time for 2) the learner drives 20 training episodes with the paper's switching
# while the experts label every frame it visits; the modes are then cloned again on the expert
# demonstrations plus every round so far.
# policies/safenav-il.yaml continues from here with the paper's PPO schedule.
name: imitation
dataset: data/pointnav-safenav
split: train
init_from: runs/bc/policy.pt
phases:
  - name: dagger
    kind: dagger
    act: [normal, collision_avoidance, tracking_failure_avoidance]
    learn: [normal, collision_avoidance, tracking_failure_avoidance]
    imitation: {datasets: [data/record-expert], epochs: 3, rounds: 2, episodes_per_round: 20}
env: {max_episode_steps: 300}
stack: {pose: ground_truth}
