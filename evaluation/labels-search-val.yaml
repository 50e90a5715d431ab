# The mode experts' ceiling after session 10's two changes, on the validation split (never on test):
# the label driver (planner: labels; a perfect clone of the labels) on the 10 val episodes of
# labels-val.yaml whose runs finished in session 9 (val_000, val_001 x 5; same settings and seeds: 1
# trial, Nav-SLAM in the loop, 500 steps), so each run pairs with its "Labels (rendered)" run there
# (evaluation/results/labels-val/runs-partial.json). The labels of datasets/record-labels.yaml:
# collision avoidance pays experts.lose_track_penalty (2.0) for a first step into a blind or swapped
# view (session 9's labels are lose_track_penalty: 0), and the normal expert searches 3-step sequences
# (experts.normal: search) instead of the oracle's steering order, seeing its turning radius and the
# near-wall trigger of collision avoidance.
name: labels-search-val
dataset: data/pointnav-safenav
split: val
scenes: [val_000, val_001]
episodes_per_scene: 5
trials: 1
methods:
  - {name: Labels (rendered + search), planner: labels, expert: {experts: {views: rendered, normal: search}}}
compare: []
env: {max_episode_steps: 500}
stack: {pose: slam}
workers: 2
figure_episodes: 2
rerun_episodes: 0
