# Does the nav-map shield stop the clone's collisions with the current Nav-SLAM? Session 17 found every one
# of bc-labels-more's 35 val collisions against an obstacle the camera had seen before (28 outside the view
# at contact); session 13's shield (toolkit/planning/shield.py) had been measured before that, when the
# obstacles hit were often not on the map yet. The same 50 paired val runs as evaluation/rays-val.yaml
# (Nav-SLAM, 500 steps, most likely action), so BC-labels-more's parts are the same runs. `escape`: where no
# action of the mode keeps the margin (facing a wall closely, every turn also drives forward), back up.
# Selection only: the test split waits for the winner (evaluation/safenav-budget.yaml).
name: shield-val
dataset: data/pointnav-safenav
split: val
episodes_per_scene: 10
trials: 1
methods:
  - {name: BC-labels-more, planner: policy, checkpoint: policies/trained/bc-labels-more/policy.pt, train_config: policies/bc-labels-more.yaml, deterministic: true, learning: true}
  - {name: BC-labels-more + shield, planner: policy, checkpoint: policies/trained/bc-labels-more/policy.pt, train_config: policies/bc-labels-more.yaml, deterministic: true, learning: true, shield: {enabled: true, margin: 0.02, steps: 1}}
  - {name: BC-labels-more + shield + escape, planner: policy, checkpoint: policies/trained/bc-labels-more/policy.pt, train_config: policies/bc-labels-more.yaml, deterministic: true, learning: true, shield: {enabled: true, margin: 0.02, steps: 1, escape: true}}
  - {name: BC-labels-more + shield 3 + escape, planner: policy, checkpoint: policies/trained/bc-labels-more/policy.pt, train_config: policies/bc-labels-more.yaml, deterministic: true, learning: true, shield: {enabled: true, margin: 0.02, steps: 3, escape: true}}
compare: [[BC-labels-more, BC-labels-more + shield], [BC-labels-more + shield, BC-labels-more + shield + escape], [BC-labels-more, BC-labels-more + shield 3 + escape]]
env: {max_episode_steps: 500}
stack: {pose: slam}
workers: 2
figure_episodes: 2
rerun_episodes: 0
