# Tuning run of the privileged experts on the validation split (never on test): the Safe expert
# (feature-aware A* + mode experts + the paper's switching) against the shortest-path oracle, Nav-SLAM in the loop. 5 val apartments x 5 episodes x 1 trial.
name: experts-val
dataset: data/pointnav-safenav
split: val
episodes_per_scene: 5
trials: 1
methods:
  - {name: Safe expert, planner: expert}
  - {name: Oracle, planner: oracle}
compare: [[Oracle, Safe expert]]
env: {max_episode_steps: 500}
stack: {pose: slam}
workers: 2
figure_episodes: 2
rerun_episodes: 0
