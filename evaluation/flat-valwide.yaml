# Selection on apartments that span the featureless range as the test split does (datasets/pointnav-safenav-valwide.yaml:
# 5 new apartments, walls 0 -> 0.9, floor 0 -> 0.7, furniture 0 -> 0.6 plain in order, their first 10 episodes, Nav-SLAM in the
# loop, 500 steps). The val split of evaluation/flat-val.yaml has no apartment plainer than walls 0.39, and its SR
# overstated test's by 0.2-0.25 for every selected row (docs/evaluation.md, "Why the val split overstates the test
# split"); this split is the one to select on from session 29.
# - The session-28 selection (evaluation/flat-val.yaml's last row: val SR 0.52, test 0.28).
# - View planner (session 22, toolkit/experts/viewplan.py): no learned mode, the Safe expert's view-aware lattice on
#   the robot's own nav map and texture map; on flat-val's feature-rich apartments it collided (CR 0.42), but it is
#   the one method without privileged knowledge that plans its views.
# - ... + stuck 3 (session 29): the selection, and where a step starts from the same spot (5 cm, 6 deg) for the third
#   time within 36 steps, the spot joins the blank spots (shield.stuck_revisits), so the stack's blank cost (5 on a
#   0.3 m disc 0.5 m ahead) moves the next plans' waypoints off it: on this split 13 of the selection's first 18
#   timeouts ended in an exact cycle of turns and escapes (R L L R B B, 1,000 features in view); chosen before the run.
#   Stopped after val_000 and 001 (moved last, so the rows above run first): the spots were found (2-20 a run)
#   but 16 of the 20 runs took the same actions step for step; the plans' waypoints do not steer a robot that the
#   shield's trapped rules drive (0 goals gained or lost, a timeout became a collision; docs/policies.md, session 29).
# - ... + stuck 3 hold (session 29; all 50 runs in session 30: 14 goals, the selection 11, 3 gained and 0 lost, p = 0.25;
#   the selection since, test SR 0.31 [0.23, 0.41]):
#   the same, and the step last taken from the spot held out for undo_hold (4) steps (shield.stuck_hold), so what the
#   shield allows there changes and the cycle's first step with it.
# - ... + patience 100 (session 30): the selection, and after 100 steps in which the estimated pose came no 0.25 m nearer
#   the goal than ever before, 30 bold steps (shield.patience, bold_steps): the normal mode acts wherever the switching
#   would pick another and the shield's undo, held-back and stuck rules rest, the margin alone stands; a timeout fails
#   as a lost track does, and 20 of the selection's 27 timeouts here were exact cycles of those modes and rules. The
#   two numbers were chosen before the run (100: the selection's successes here went at most 302 steps without such
#   progress, 3 of 16 more than 100; 30: five of the six-step cycles).
# - ... + patience 100 reverse (session 30): the same, the bold spells backing towards the waypoint with the camera
#   facing away from it (shield.bold: reverse; the Safe expert's way past a blank stretch, BBBB...): on two runs of
#   val_004 the normal spells lost the track within 3 frames of facing the blank wall towards the goal.
# - View planner + shield 8 (session 29): the same behind the policies' nav-map shield (margin 0.02 m over 8 repeats of
#   each action; toolkit/planning/shielded.py): its collisions came from plans that hug what the map shows, which the
#   shield's look-ahead keeps clear of; one setting, the policies' own, chosen before the run.
# - DWA: the classic local planner on the same SLAM map (session 31: SR 0.12 [0.06, 0.24], TFR 0.84; the stuck-3-hold
#   selection gains 10 goals on it and loses 2, p = 0.039).
# - Oracle (session 31: SR 0.48 [0.35, 0.61], TFR 0.52; against the selection 13 goals to 3, p = 0.021).
# - Safe expert (session 31: SR 0.90 [0.79, 0.96], TFR 0.10; goals 10, 10, 10, 10, 5 per apartment).
# - Oracle (privileged: true map and pose, shortest path, no view) and Safe expert (privileged: the rendered views
#   too): how much of each apartment a path that ignores the views, and one that plans them, can reach.
name: flat-valwide
dataset: data/pointnav-safenav-valwide
split: val
episodes_per_scene: 10
trials: 1
methods:
  - {name: Flat-PPO-seen-long + shield 8 + undo 280 + most steps + escape + undo forward + blank ahead 5 + held back, planner: policy, checkpoint: policies/trained/flat-ppo-seen-long/policy.pt, train_config: policies/flat-ppo-seen-long.yaml, deterministic: true, learning: true, shield: {enabled: true, margin: 0.02, steps: 8, undo_blank: 280, trapped: most_steps, escape: true, undo_forward: true, held_back: true}, stack: {blank_cost: 5.0, blank_radius: 0.3, blank_ahead: 0.5}}
  - {name: View planner + shield 8, planner: view, shield: {enabled: true, margin: 0.02, steps: 8}}
  - {name: DWA, planner: dwa}
  - {name: Oracle, planner: oracle}
  - {name: View planner, planner: view}
  - {name: Safe expert, planner: expert}
  - {name: Flat-PPO-seen-long + shield 8 + undo 280 + most steps + escape + undo forward + blank ahead 5 + held back + stuck 3, planner: policy, checkpoint: policies/trained/flat-ppo-seen-long/policy.pt, train_config: policies/flat-ppo-seen-long.yaml, deterministic: true, learning: true, shield: {enabled: true, margin: 0.02, steps: 8, undo_blank: 280, trapped: most_steps, escape: true, undo_forward: true, held_back: true, stuck_revisits: 3}, stack: {blank_cost: 5.0, blank_radius: 0.3, blank_ahead: 0.5}}
  - {name: Flat-PPO-seen-long + shield 8 + undo 280 + most steps + escape + undo forward + blank ahead 5 + held back + stuck 3 hold, planner: policy, checkpoint: policies/trained/flat-ppo-seen-long/policy.pt, train_config: policies/flat-ppo-seen-long.yaml, deterministic: true, learning: true, shield: {enabled: true, margin: 0.02, steps: 8, undo_blank: 280, trapped: most_steps, escape: true, undo_forward: true, held_back: true, stuck_revisits: 3, stuck_hold: true}, stack: {blank_cost: 5.0, blank_radius: 0.3, blank_ahead: 0.5}}
  - {name: Flat-PPO-seen-long + shield 8 + undo 280 + most steps + escape + undo forward + blank ahead 5 + held back + patience 100, planner: policy, checkpoint: policies/trained/flat-ppo-seen-long/policy.pt, train_config: policies/flat-ppo-seen-long.yaml, deterministic: true, learning: true, shield: {enabled: true, margin: 0.02, steps: 8, undo_blank: 280, trapped: most_steps, escape: true, undo_forward: true, held_back: true, patience: 100, bold_steps: 30}, stack: {blank_cost: 5.0, blank_radius: 0.3, blank_ahead: 0.5}}
  - {name: Flat-PPO-seen-long + shield 8 + undo 280 + most steps + escape + undo forward + blank ahead 5 + held back + patience 100 reverse, planner: policy, checkpoint: policies/trained/flat-ppo-seen-long/policy.pt, train_config: policies/flat-ppo-seen-long.yaml, deterministic: true, learning: true, shield: {enabled: true, margin: 0.02, steps: 8, undo_blank: 280, trapped: most_steps, escape: true, undo_forward: true, held_back: true, patience: 100, bold_steps: 30, bold: reverse}, stack: {blank_cost: 5.0, blank_radius: 0.3, blank_ahead: 0.5}}
compare: [[DWA, Flat-PPO-seen-long + shield 8 + undo 280 + most steps + escape + undo forward + blank ahead 5 + held back], [Flat-PPO-seen-long + shield 8 + undo 280 + most steps + escape + undo forward + blank ahead 5 + held back, Flat-PPO-seen-long + shield 8 + undo 280 + most steps + escape + undo forward + blank ahead 5 + held back + patience 100], [Flat-PPO-seen-long + shield 8 + undo 280 + most steps + escape + undo forward + blank ahead 5 + held back, Flat-PPO-seen-long + shield 8 + undo 280 + most steps + escape + undo forward + blank ahead 5 + held back + patience 100 reverse], [Flat-PPO-seen-long + shield 8 + undo 280 + most steps + escape + undo forward + blank ahead 5 + held back, Flat-PPO-seen-long + shield 8 + undo 280 + most steps + escape + undo forward + blank ahead 5 + held back + stuck 3], [Flat-PPO-seen-long + shield 8 + undo 280 + most steps + escape + undo forward + blank ahead 5 + held back, Flat-PPO-seen-long + shield 8 + undo 280 + most steps + escape + undo forward + blank ahead 5 + held back + stuck 3 hold], [View planner + shield 8, Flat-PPO-seen-long + shield 8 + undo 280 + most steps + escape + undo forward + blank ahead 5 + held back], [View planner, View planner + shield 8], [Oracle, Safe expert]]
env: {max_episode_steps: 500}
stack: {pose: slam}
workers: 2
figure_episodes: 2
rerun_episodes: 0
