# Selection run on the validation split (never on test), on the episodes and settings of
# evaluation/bc-labels-val.yaml (5 val apartments x 5 episodes, 1 trial, Nav-SLAM in the loop, 500 steps,
# the most likely action), under simulator revision 2 (walls nearer than the 0.1 m depth range render:
# toolkit/sim/__init__.py). BC-labels-more: policies/bc-labels-more.yaml, rerun under revision 2 (its
# bc-labels-val rows are revision 1). BC-labels-near: its collision avoidance cloned again with the label
# driver's frames from starts next to obstacles (datasets/record-labels-near.yaml, policies/bc-labels-near.yaml).
# +shield: the same checkpoint, its actions checked against the nav map (toolkit/planning/shield.py).
name: ca-near-val
dataset: data/pointnav-safenav
split: val
episodes_per_scene: 5
trials: 1
methods:
  - {name: BC-labels-more, planner: policy, checkpoint: policies/trained/bc-labels-more/policy.pt, train_config: policies/bc-labels-more.yaml, deterministic: true, learning: true}
  - {name: BC-labels-more+shield, planner: policy, checkpoint: policies/trained/bc-labels-more/policy.pt, train_config: policies/bc-labels-more.yaml, deterministic: true, learning: true, shield: {enabled: true}}
  - {name: BC-labels-near, planner: policy, checkpoint: policies/trained/bc-labels-near/policy.pt, train_config: policies/bc-labels-near.yaml, deterministic: true, learning: true}
compare: [[BC-labels-more, BC-labels-more+shield], [BC-labels-more, BC-labels-near]]
env: {max_episode_steps: 500}
stack: {pose: slam}
workers: 2
figure_episodes: 2
rerun_episodes: 0
