# Does the nav-map shield stop the clone's collisions with the current Nav-SLAM? Session 17 found every one
# of bc-labels-more's 35 val collisions against an obstacle the camera had seen before (28 outside the view
# at contact); session 13's shield (toolkit/planning/shield.py) had been measured before that, when the
# obstacles hit were often not on the map yet. The same 50 paired val runs as evaluation/rays-val.yaml
# (Nav-SLAM, 500 steps, most likely action), so BC-labels-more's parts are the same runs.
# Also measured, then stopped (parts kept in results/shield-val/parts): the shield with `escape: true` (where no
# action of the mode keeps the margin -- facing a wall closely every turn also drives forward -- back up), on
# val_000 and val_001: 18 of 20 runs timed out at 500 steps (1,905 + 1,506 backward escapes: the clone drives
# at the wall again after each), 1 collision, 1 tracking failure, no goal (the same 20 runs without a shield:
# 18 collisions, 2 timeouts, no goal). Add it back to `methods` to finish it:
#   - {name: BC-labels-more + shield + escape, planner: policy, checkpoint: policies/trained/bc-labels-more/policy.pt, train_config: policies/bc-labels-more.yaml, deterministic: true, learning: true, shield: {enabled: true, margin: 0.02, steps: 1, escape: true}}
# Selection only: the test split waits for the winner (evaluation/safenav-budget.yaml).
name: shield-val
dataset: data/pointnav-safenav
split: val
episodes_per_scene: 10
trials: 1
methods:
  - {name: BC-labels-more, planner: policy, checkpoint: policies/trained/bc-labels-more/policy.pt, train_config: policies/bc-labels-more.yaml, deterministic: true, learning: true}
  - {name: BC-labels-more + shield, planner: policy, checkpoint: policies/trained/bc-labels-more/policy.pt, train_config: policies/bc-labels-more.yaml, deterministic: true, learning: true, shield: {enabled: true, margin: 0.02, steps: 1}}
compare: [[BC-labels-more, BC-labels-more + shield]]
env: {max_episode_steps: 500}
stack: {pose: slam}
workers: 2
figure_episodes: 2
rerun_episodes: 0
