# The 100-run protocol (issue #15): all 20 test episodes of each of the 5 test apartments, 1 trial, Nav-SLAM
# in the loop, 500 steps; evaluation/safenav.yaml stays the paper's (5 trials). The learned policies are
# selected on the val split (docs/policies.md), never here.
# Needs the test split of data/pointnav-safenav: the whole dataset, or only it (34 min on 2 cores):
#   safenav generate datasets/pointnav-safenav.yaml --set 'splits={test: {scenes: 5, episodes_per_scene: 20, featureless_schedule: linspace}}'
# Rows, in the order they run (parts are kept, so an interrupted run resumes where it stopped):
# - Safe-Nav-IL: the three Safe-Nav modes cloned from the label driver (policies/bc-labels-more.yaml), the
#   best of the val selections of sessions 12-13 (evaluation/bc-labels-val.yaml, ca-near-val.yaml).
# - DWA: the classic local planner on the same SLAM map.
# - Baseline-IL: the same checkpoint acting with its normal mode only (`modes: [normal]`): the paper's
#   Baseline (normal mode alone, same training budget), i.e. Safe-Nav-IL with its switching ablated.
# - Safe expert, Oracle: privileged (ground-truth map and trackability), the ceilings.
# - Safe-Nav-PPO / Baseline-PPO / PPO: the paper's PPO from scratch with its three modes, normal mode only,
#   and end-to-end (policies/safenav.yaml, baseline.yaml, ppo_e2e.yaml; ~13k frames on 2 cores).
# - Safe-Nav-Flat + shield 8 (session 21): the best val SR since (evaluation/flat-val.yaml: SR 0.28 [0.17, 0.42],
#   CR 0.14, 50 paired val runs): Flat-PPO's normal and collision-avoidance modes (the paper's PPO in the flat
#   simulator, policies/flat-ppo.yaml), bc-labels-more's tracking-failure avoidance, and the nav-map shield
#   checking 8 repeats of each action (not in the paper; docs/policies.md, session 20).
# - Safe-Nav-Flat-seen-long + shield 8 (session 21): the val selection after it (SR 0.34 [0.22, 0.48], CR 0.12 on
#   the same 50 val runs): Flat-PPO continued with seen-map waypoints (policies/flat-ppo-seen-long.yaml, shipped
#   after 22 of its 70 iterations), the same shield.
# - Safe-Nav-Flat-seen-long + shield 8 + undo 280 (session 24): the val selection since (SR 0.40 [0.28, 0.54], SPL
#   0.34, CR 0.20, TFR 0.26 on the same 50 val runs; p = 0.51 against the row above): the same policy and shield, a
#   turn that took the ORB count below 280 turned back at once (shield.undo_blank, not in the paper).
# - Safe-Nav-Flat-seen-long + shield 8 + undo 280 + most steps + escape + undo forward (session 25): the val selection
#   since (SR 0.48, CR 0.02, TFR 0.26 on the same 50 val runs): the same, and where no action keeps the margin over
#   the 8 repeats, the policy's choice among those clear for the most repeats, backing out where none clears one
#   (shield.trapped: most_steps, escape), and a forward step that blanked the view undone by a step back
#   (shield.undo_forward); none of it in the paper.
# - ... + blank ahead 5 + held back (session 28): the val selection since (SR 0.52 [0.39, 0.65], CR 0.02, TFR 0.16
#   on the same 50 val runs): the same, later A* plans charging 5 more per cell within 0.3 m of the point 0.5 m
#   ahead of where a forward step blanked the view (stack.blank_ahead), and where only the held-out (undone) step
#   keeps the margin, a step back instead of that step again (shield.held_back); none of it in the paper.
# - ... + stuck 3 hold (session 30): the flat-valwide selection (SR 0.28 [0.18, 0.42] against 0.22 on its 50 runs, 3
#   goals gained, none lost): the same, and where a step starts from the same spot (5 cm, 6 deg) for the third time
#   within 36 steps, the spot joins the blank spots the A* prices and the step last taken there is held out for 4
#   steps (shield.stuck_revisits, stuck_hold); not in the paper.
name: safenav-budget
dataset: data/pointnav-safenav
split: test
episodes_per_scene: 20
trials: 1
methods:
  - {name: Safe-Nav-IL, planner: policy, checkpoint: policies/trained/bc-labels-more/policy.pt, train_config: policies/bc-labels-more.yaml, deterministic: true, learning: true}
  - {name: DWA, planner: dwa}
  - {name: Baseline-IL, planner: policy, checkpoint: policies/trained/bc-labels-more/policy.pt, train_config: policies/bc-labels-more.yaml, deterministic: true, learning: true, modes: [normal]}
  - {name: Safe expert, planner: expert}
  - {name: Oracle, planner: oracle}
  - {name: Safe-Nav-PPO, planner: policy, checkpoint: policies/trained/safenav/policy.pt, train_config: policies/safenav.yaml, learning: true}
  - {name: Baseline-PPO, planner: policy, checkpoint: policies/trained/baseline/policy.pt, train_config: policies/baseline.yaml, learning: true}
  - {name: PPO, planner: policy, checkpoint: policies/trained/ppo_e2e/policy.pt, train_config: policies/ppo_e2e.yaml, learning: true}
  - {name: Safe-Nav-Flat + shield 8, planner: policy, checkpoint: policies/trained/flat-ppo/policy.pt, train_config: policies/flat-ppo.yaml, deterministic: true, learning: true, shield: {enabled: true, margin: 0.02, steps: 8}}
  - {name: Safe-Nav-Flat-seen-long + shield 8, planner: policy, checkpoint: policies/trained/flat-ppo-seen-long/policy.pt, train_config: policies/flat-ppo-seen-long.yaml, deterministic: true, learning: true, shield: {enabled: true, margin: 0.02, steps: 8}}
  - {name: Safe-Nav-Flat-seen-long + shield 8 + undo 280, planner: policy, checkpoint: policies/trained/flat-ppo-seen-long/policy.pt, train_config: policies/flat-ppo-seen-long.yaml, deterministic: true, learning: true, shield: {enabled: true, margin: 0.02, steps: 8, undo_blank: 280}}
  - {name: Safe-Nav-Flat-seen-long + shield 8 + undo 280 + most steps + escape + undo forward, planner: policy, checkpoint: policies/trained/flat-ppo-seen-long/policy.pt, train_config: policies/flat-ppo-seen-long.yaml, deterministic: true, learning: true, shield: {enabled: true, margin: 0.02, steps: 8, undo_blank: 280, trapped: most_steps, escape: true, undo_forward: true}}
  - {name: Safe-Nav-Flat-seen-long + shield 8 + undo 280 + most steps + escape + undo forward + blank ahead 5 + held back, planner: policy, checkpoint: policies/trained/flat-ppo-seen-long/policy.pt, train_config: policies/flat-ppo-seen-long.yaml, deterministic: true, learning: true, shield: {enabled: true, margin: 0.02, steps: 8, undo_blank: 280, trapped: most_steps, escape: true, undo_forward: true, held_back: true}, stack: {blank_cost: 5.0, blank_radius: 0.3, blank_ahead: 0.5}}
  - {name: Safe-Nav-Flat-seen-long + shield 8 + undo 280 + most steps + escape + undo forward + blank ahead 5 + held back + stuck 3 hold, planner: policy, checkpoint: policies/trained/flat-ppo-seen-long/policy.pt, train_config: policies/flat-ppo-seen-long.yaml, deterministic: true, learning: true, shield: {enabled: true, margin: 0.02, steps: 8, undo_blank: 280, trapped: most_steps, escape: true, undo_forward: true, held_back: true, stuck_revisits: 3, stuck_hold: true}, stack: {blank_cost: 5.0, blank_radius: 0.3, blank_ahead: 0.5}}
compare: [[DWA, Safe-Nav-IL], [Baseline-IL, Safe-Nav-IL], [Safe-Nav-PPO, Safe-Nav-IL], [Baseline-PPO, Safe-Nav-PPO], [DWA, Safe-Nav-Flat + shield 8], [Safe-Nav-IL, Safe-Nav-Flat + shield 8], [DWA, Safe-Nav-Flat-seen-long + shield 8], [Safe-Nav-Flat + shield 8, Safe-Nav-Flat-seen-long + shield 8], [DWA, Safe-Nav-Flat-seen-long + shield 8 + undo 280], [Safe-Nav-Flat-seen-long + shield 8, Safe-Nav-Flat-seen-long + shield 8 + undo 280], [DWA, Safe-Nav-Flat-seen-long + shield 8 + undo 280 + most steps + escape + undo forward], [Safe-Nav-Flat-seen-long + shield 8 + undo 280, Safe-Nav-Flat-seen-long + shield 8 + undo 280 + most steps + escape + undo forward], [Baseline-IL, Safe-Nav-Flat-seen-long + shield 8 + undo 280 + most steps + escape + undo forward], [Safe-Nav-Flat-seen-long + shield 8 + undo 280 + most steps + escape + undo forward, Safe-Nav-Flat-seen-long + shield 8 + undo 280 + most steps + escape + undo forward + blank ahead 5 + held back], [DWA, Safe-Nav-Flat-seen-long + shield 8 + undo 280 + most steps + escape + undo forward + blank ahead 5 + held back], [Safe-Nav-Flat-seen-long + shield 8 + undo 280 + most steps + escape + undo forward + blank ahead 5 + held back, Safe-Nav-Flat-seen-long + shield 8 + undo 280 + most steps + escape + undo forward + blank ahead 5 + held back + stuck 3 hold]]
env: {max_episode_steps: 500}
stack: {pose: slam}
workers: 2
figure_episodes: 2
rerun_episodes: 1
