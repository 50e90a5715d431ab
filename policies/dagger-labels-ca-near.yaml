# The modes of policies/dagger-labels.yaml with collision avoidance cloned again on more of the frames it
# meets: besides the frames where the paper's switching picks it (d_min < Th_depth = 0.3 m for 2 steps:
# 398 in data/record-labels), every frame whose nearest depth is under 0.5 m (Th_depth plus two forward
# steps of 0.1 m: 774 more there), each labelled by the collision-avoidance expert, which labels every
# frame. The evaluations showed the clones colliding in collision avoidance within 5-13 steps of the
# start (evaluation/results/bc-labels-val/figures/failures_collision.png). Needs the runs of
# `safenav train policies/dagger-labels.yaml` (its demonstrations and DAgger rounds). Starting from
# DAgger's weights, the validation loss rose after the first epoch: the epoch with the lowest is kept.
name: dagger-labels-ca-near
dataset: data/pointnav-safenav
split: train
init_from: runs/dagger-labels/policy.pt
phases:
  - name: ca-near
    kind: imitation
    act: [normal, collision_avoidance, tracking_failure_avoidance]
    learn: [collision_avoidance]
    imitation:
      datasets: [data/record-labels, runs/dagger-labels/dagger/dagger-0, runs/dagger-labels/dagger/dagger-1]
      epochs: 8
      keep: best_val
      collision_frames_m: 0.5
env: {max_episode_steps: 300}
stack: {pose: ground_truth}
