# `make demo`: the shipped Safe-Nav checkpoint against DWA and Baseline on the demo test scene, with
# the privileged Safe expert as the upper bound (4 episodes, 1 trial, Nav-SLAM in the loop; a few
# minutes on a 2-core CPU).
name: demo
dataset: data/demo
split: test
trials: 1
methods:
  - {name: Safe-Nav, planner: policy, checkpoint: policies/trained/safenav/policy.pt, train_config: policies/safenav.yaml, learning: true}
  - {name: Baseline, planner: policy, checkpoint: policies/trained/baseline/policy.pt, train_config: policies/baseline.yaml, learning: true}
  - {name: DWA, planner: dwa}
  - {name: Safe expert, planner: expert}
compare: [[DWA, Safe-Nav], [Baseline, Safe-Nav]]
env: {max_episode_steps: 150}
stack: {pose: slam}
results_dir: out/eval
workers: 2
figure_episodes: 1
rerun_episodes: 1
