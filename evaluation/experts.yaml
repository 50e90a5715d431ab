# The privileged experts on the test split: the Safe expert (feature-aware A* on the ground-truth map +
# the three mode experts with the paper's switching) against the shortest-path oracle, Nav-SLAM in the
# loop judging tracking failure. All 20 episodes of each of the 5 test apartments, 1 trial: 100 runs
# per method. Tuned on evaluation/experts-val.yaml only.
name: experts
dataset: data/pointnav-safenav
split: test
trials: 1
methods:
  - {name: Safe expert, planner: expert}
  - {name: Oracle, planner: oracle}
compare: [[Oracle, Safe expert]]
env: {max_episode_steps: 500}
stack: {pose: slam}
workers: 2
figure_episodes: 3
rerun_episodes: 1
