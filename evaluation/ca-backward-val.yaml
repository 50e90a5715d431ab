# Collision avoidance with the backward action (policies/bc-ca-backward.yaml, not in the paper) against the
# three-action clones it starts from, on the same 25 val runs as evaluation/ca-near-val.yaml (Nav-SLAM,
# 500 steps, most likely action): BC-labels-near learnt from the same frames without the backward labels,
# so BC-labels-near vs BC-ca-backward isolates the action.
name: ca-backward-val
dataset: data/pointnav-safenav
split: val
episodes_per_scene: 5
trials: 1
methods:
  - {name: BC-labels-more, planner: policy, checkpoint: policies/trained/bc-labels-more/policy.pt, train_config: policies/bc-labels-more.yaml, deterministic: true, learning: true}
  - {name: BC-labels-near, planner: policy, checkpoint: policies/trained/bc-labels-near/policy.pt, train_config: policies/bc-labels-near.yaml, deterministic: true, learning: true}
  - {name: BC-ca-backward, planner: policy, checkpoint: runs/bc-ca-backward/policy.pt, train_config: policies/bc-ca-backward.yaml, deterministic: true, learning: true}
compare: [[BC-labels-more, BC-ca-backward], [BC-labels-near, BC-ca-backward]]
env: {max_episode_steps: 500}
stack: {pose: slam}
workers: 2
figure_episodes: 2
rerun_episodes: 0
