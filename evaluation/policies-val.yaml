# Selection run of the learned policies on the validation split (never on test), with the settings of
# evaluation/experts-val.yaml so the rows sit beside the Safe expert's and the oracle's there: 5 val
# apartments x 5 episodes x 1 trial, Nav-SLAM in the loop, 500 steps, the most likely action.
# BC: policies/bc.yaml (each mode clones its mode expert; the normal mode follows the held waypoint).
# BC-driver: policies/bc-driver.yaml (each mode clones the Safe expert's own actions).
# BC+DAgger: policies/imitation.yaml (BC, then 2 DAgger rounds of 20 learner-driven, expert-labelled episodes).
name: policies-val
dataset: data/pointnav-safenav
split: val
episodes_per_scene: 5
trials: 1
methods:
  - {name: BC, planner: policy, checkpoint: policies/trained/bc/policy.pt, train_config: policies/bc.yaml, deterministic: true, learning: true}
  - {name: BC-driver, planner: policy, checkpoint: policies/trained/bc-driver/policy.pt, train_config: policies/bc-driver.yaml, deterministic: true, learning: true}
  - {name: BC+DAgger, planner: policy, checkpoint: policies/trained/imitation/policy.pt, train_config: policies/imitation.yaml, deterministic: true, learning: true}
compare: [[BC, BC-driver], [BC, BC+DAgger]]
env: {max_episode_steps: 500}
stack: {pose: slam}
workers: 2
figure_episodes: 2
rerun_episodes: 0
