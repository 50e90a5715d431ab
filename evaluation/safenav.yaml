# The paper's evaluation: Safe-Nav, Baseline, DWA, end-to-end PPO and the oracle on the 5 test
# apartments of pointnav-safenav (never used for training), 5 trials per episode, Nav-SLAM in the loop.
name: safenav
dataset: data/pointnav-safenav
split: test
trials: 5
methods:
  - {name: Safe-Nav, planner: policy, checkpoint: policies/trained/safenav/policy.pt, train_config: policies/safenav.yaml, learning: true}
  - {name: Baseline, planner: policy, checkpoint: policies/trained/baseline/policy.pt, train_config: policies/baseline.yaml, learning: true}
  - {name: Safe-Nav-SLAM, planner: policy, checkpoint: policies/trained/safenav-slam/policy.pt, train_config: policies/safenav-slam.yaml, learning: true}
  - {name: PPO, planner: policy, checkpoint: policies/trained/ppo_e2e/policy.pt, train_config: policies/ppo_e2e.yaml, learning: true}
  - {name: DWA, planner: dwa}
  - {name: Oracle, planner: oracle}
compare: [[DWA, Safe-Nav], [Baseline, Safe-Nav]]
env: {max_episode_steps: 500}
stack: {pose: slam}
workers: 2
figure_episodes: 3
rerun_episodes: 1
