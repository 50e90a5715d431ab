# The ceiling of imitation with mode-expert targets, on the validation split (never on test): the label
# driver (planner: labels) drives by the mode experts' labels with the paper's switching and the learned
# modes' waypoint holding, i.e. what a perfect clone of those labels would do. Same episodes and
# settings as evaluation/experts-val.yaml and policies-val.yaml (5 val apartments x 5 episodes, 1 trial,
# Nav-SLAM in the loop, 500 steps), so the rows sit beside the Safe expert's and the learned policies'.
# Labels (map): the mode experts judge views by the trackability map (the labels of session 8).
# Labels (rendered): experts.views: rendered, as in session 9 (lose_track_penalty: 0: collision avoidance
# by clearance only; the normal expert skips steps into blind or swapped views,
# tracking-failure avoidance counts rendered features).
name: labels-val
dataset: data/pointnav-safenav
split: val
episodes_per_scene: 5
trials: 1
methods:
  - {name: Labels (map), planner: labels}
  - {name: Labels (rendered), planner: labels, expert: {experts: {views: rendered, lose_track_penalty: 0}}}
compare: [[Labels (map), Labels (rendered)]]
env: {max_episode_steps: 500}
stack: {pose: slam}
workers: 2
figure_episodes: 2
rerun_episodes: 0
