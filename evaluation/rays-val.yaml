# Does a memory of the sides help the clone? bc-labels-more (the selected clone) against bc-rays (the same
# weights, fine-tuned with observation.map_rays: 24 range rays on the robot's own nav map), paired on the
# first 10 episodes of each val apartment (50 runs), Nav-SLAM in the loop, 500 steps, most likely action.
# BC-refit (policies/bc-refit.yaml) is the control: the same fine-tuning without the rays.
# Selection only: the test split waits for the winner (evaluation/safenav-budget.yaml).
name: rays-val
dataset: data/pointnav-safenav
split: val
episodes_per_scene: 10
trials: 1
methods:
  - {name: BC-labels-more, planner: policy, checkpoint: policies/trained/bc-labels-more/policy.pt, train_config: policies/bc-labels-more.yaml, deterministic: true, learning: true}
  - {name: BC-rays, planner: policy, checkpoint: policies/trained/bc-rays/policy.pt, train_config: policies/bc-rays.yaml, deterministic: true, learning: true}
  - {name: BC-refit, planner: policy, checkpoint: policies/trained/bc-refit/policy.pt, train_config: policies/bc-refit.yaml, deterministic: true, learning: true}
compare: [[BC-labels-more, BC-rays], [BC-refit, BC-rays], [BC-labels-more, BC-refit]]
env: {max_episode_steps: 500}
stack: {pose: slam}
workers: 2
figure_episodes: 2
rerun_episodes: 0
