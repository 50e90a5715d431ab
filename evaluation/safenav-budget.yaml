# The evaluation of evaluation/safenav.yaml cut to what a 2-core CPU runs in minutes: the same 5 test
# apartments, 2 episodes each, 2 trials.
name: safenav-budget
dataset: data/pointnav-safenav
split: test
episodes_per_scene: 2
trials: 2
methods:
  - {name: Safe-Nav, planner: policy, checkpoint: policies/trained/safenav/policy.pt, train_config: policies/safenav.yaml, learning: true}
  - {name: Baseline, planner: policy, checkpoint: policies/trained/baseline/policy.pt, train_config: policies/baseline.yaml, learning: true}
  - {name: Safe-Nav-SLAM, planner: policy, checkpoint: policies/trained/safenav-slam/policy.pt, train_config: policies/safenav-slam.yaml, learning: true}
  - {name: PPO, planner: policy, checkpoint: policies/trained/ppo_e2e/policy.pt, train_config: policies/ppo_e2e.yaml, learning: true}
  - {name: DWA, planner: dwa}
  - {name: Oracle, planner: oracle}
compare: [[DWA, Safe-Nav], [Baseline, Safe-Nav]]
env: {max_episode_steps: 300}
stack: {pose: slam}
workers: 2
figure_episodes: 2
rerun_episodes: 1
