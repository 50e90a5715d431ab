# Selection run on the validation split (never on test): behaviour cloning on the label driver's
# demonstrations (policies/bc-labels.yaml: no driver / label mismatch, rendered-view labels with
# session 10's collision avoidance and searching normal expert, DART noise) against session 8's best
# policy (BC + 2 DAgger rounds on map-judged labels, policies/imitation.yaml), paired on the episodes
# and settings of evaluation/policies-val.yaml, labels-val.yaml and experts-val.yaml (5 val apartments
# x 5 episodes, 1 trial, Nav-SLAM in the loop, 500 steps, the most likely action).
# DAgger-labels: policies/dagger-labels.yaml, 2 DAgger rounds from BC-labels with the same experts;
# DAgger-labels+CA-near: its collision avoidance cloned again with the frames under 0.5 m of depth
# (policies/dagger-labels-ca-near.yaml). BC-labels-more: policies/bc-labels-more.yaml, BC on 100
# demonstrations from 4 apartments (instead of 40 from 2) with mirrored and colour-jittered batches.
name: bc-labels-val
dataset: data/pointnav-safenav
split: val
episodes_per_scene: 5
trials: 1
methods:
  - {name: BC-labels, planner: policy, checkpoint: policies/trained/bc-labels/policy.pt, train_config: policies/bc-labels.yaml, deterministic: true, learning: true}
  - {name: BC+DAgger, planner: policy, checkpoint: policies/trained/imitation/policy.pt, train_config: policies/imitation.yaml, deterministic: true, learning: true}
  - {name: DAgger-labels, planner: policy, checkpoint: policies/trained/dagger-labels/policy.pt, train_config: policies/dagger-labels.yaml, deterministic: true, learning: true}
  - {name: DAgger-labels+CA-near, planner: policy, checkpoint: policies/trained/dagger-labels-ca-near/policy.pt, train_config: policies/dagger-labels-ca-near.yaml, deterministic: true, learning: true}
  - {name: BC-labels-more, planner: policy, checkpoint: policies/trained/bc-labels-more/policy.pt, train_config: policies/bc-labels-more.yaml, deterministic: true, learning: true}
compare: [[BC+DAgger, BC-labels], [BC-labels, DAgger-labels], [DAgger-labels, DAgger-labels+CA-near], [BC-labels, BC-labels-more]]
env: {max_episode_steps: 500}
stack: {pose: slam}
workers: 2
figure_episodes: 2
rerun_episodes: 0
