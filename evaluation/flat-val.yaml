# Do modes that read geometry and learnt where they drive (flat DAgger, policies/flat-dagger.yaml) navigate
# better than the pixel clone? The same 50 paired val runs as evaluation/rays-val.yaml and shield-val.yaml
# (the first 10 episodes of each val apartment, Nav-SLAM in the loop, 500 steps, most likely action), so
# BC-labels-more's parts are the same runs. Flat-DAgger: normal and collision avoidance from the flat
# simulator (a depth range scan and nav-map rays), tracking-failure avoidance bc-labels-more's. Flat-CA
# (policies/flat-ca.yaml): only collision avoidance from the flat world, the other two bc-labels-more's.
# Flat-DAgger th_points 500: the same checkpoint with tracking-failure avoidance taking over below 500 ORB
# features instead of Table 1's 280 (Flat-DAgger's tracking failures all came after sparse views).
# Flat-DAgger CA-back (policies/flat-dagger-ca-back.yaml): collision avoidance with <move backwards>, longer cloning.
# Flat-PPO (policies/flat-ppo.yaml): Flat-DAgger's two geometric modes after the paper's PPO in the flat world.
# Flat-PPO-seen (policies/flat-ppo-seen.yaml): Flat-PPO continued for 60 iterations with waypoints from A* on the
# map the robot has seen, as the loop plans.
# + shield 8 (session 20): Flat-PPO's checkpoint, each action checked by the nav-map shield over 8 repeats of
# it (toolkit/planning/shield.py; on 100 held-out flat episodes with seen-map waypoints it lifted Flat-PPO-seen
# from 38 goals to 65 and Flat-PPO from 31 to 62 at 5 repeats: safenav bench flat-policy --shield-steps).
# BC-labels-more + shield 8: the pixel clone, which keeps the track (TFR 0.04) and collides (CR 0.70), shielded.
# + view 280 (session 21): the shield's view check too (view_points 280 = Table 1's th_points, view_steps 2): an
# action after two repeats of which fewer than 280 of this frame's keypoints with depth would stay in view is
# replaced (Flat-PPO + shield 8 lost the track in 19 of 50 runs, most within 1-3 frames of the view turning sparse).
# (view 280 with shield.view_fallback: most_in_view -- where no action keeps 280 in view, the one that keeps the
# most -- was stopped after val_000-001: 0 goals of 20 there, Flat-PPO + shield 8 1; docs/policies.md.)
# Flat-PPO-seen-long + shield 8: policies/trained/flat-ppo-seen-long (Flat-PPO-seen + 22 PPO iterations with
# seen-map waypoints; 46 of 100 held-out flat goals unshielded, Flat-PPO 31), shielded as Flat-PPO above.
# View planner (session 22, toolkit/experts/viewplan.py): no learned mode -- the Safe expert's view-aware lattice
# search on the robot's own nav map and a texture map of the keypoints it has seen (planner: view, its defaults).
# (View planner + clearance 3 -- view.clearance_cost 3, plans paying up to 3 steps a pose near what the map shows --
# was stopped after val_000-001: 2 goals of 20 and 9 collisions, the View planner there 4 and 7; docs/policies.md.)
# Flat-PPO-seen-long-57 + shield 8 (session 23): the same run continued to 57 of its 70 iterations
# (policies/trained/flat-ppo-seen-long-57), shielded as above.
# Flat-PPO-seen-long + shield 8 + clearance 3 (session 24): the same, its A* paths paying up to 3x a cell's cost next
# to the inflation, falling to 1x 0.5 m beyond it (stack.clearance_cost / clearance_band, not in the paper): the lost
# tracks of the row above came turning in place beside a plain wall, 1,000 ORB features to none in one 12 deg turn.
# Flat-PPO-seen-long + shield 8 + undo 280 (session 24): the same, a turn after which the frame has fewer than 280
# ORB features (Table 1's th_points) turned back at once and left out for 4 steps (shield.undo_blank, not in the
# paper): the SLAM reports such a frame RECENTLY_LOST and only the third failed one LOST.
# Flat-PPO-seen-long + shield 8 + undo 280 + most steps (session 25): the same, where no action keeps the margin over
# all 8 repeats the policy's first choice among those that keep it for the most repeats (shield.trapped: most_steps)
# instead of the one whose 8-repeat sweep keeps the largest gap: on the test runs of the row above 29 of 40
# collisions came in collision avoidance, every action's 8-step sweep short of the margin in narrow space.
# Flat-PPO-seen-long + shield 8 + undo 280 + most steps + escape (session 25): the same, and where no action of the
# mode clears one repeat, backward until one clears 3 (shield.escape).
# ... + undo forward (session 25): a forward step that took the ORB count below 280 undone too, by a step back
# (shield.undo_forward): of the 13 lost tracks of undo 280, the view went blank on a forward step after an undone
# turn in several (val_000-0: 899, 324, 0 on three forward steps).
# (... + undo once -- the same, a step undone at most once from the same spot, shield.undo_repeats 1, session 26:
# 9 of that row's 12 val timeouts rocked in place to the end, the same step from the same spot undone 100-220 times,
# forward 839 -> 274 ORB features, back, forward ..., the held-out step the only one that kept the margin -- was
# stopped after val_000, 001 and 003: 5 goals of 30 against 9, 0 gained, 4 lost; 6 timeouts became lost tracks and
# 2 goals too: the blank steps it let stand lost the track; docs/policies.md.)
# (... + handover -- the same, the 4 steps after an undo acted by the tracking-failure-avoidance mode where the
# switching picks normal, shield.undo_handover, session 26: the undo restores the view at once, so the switching never
# gave that mode a step there -- was stopped after val_000 and 001: 3 goals of 20 against 8, 2 gained, 7 lost, 12
# timeouts against 5; docs/policies.md.)
# ... + blank cost 5 (session 27): where the shield undid a forward step that blanked the view, the next A* plans
# charge 5 more per cell within 0.3 m (stack.blank_cost), so a robot rocking at a blank wall gets a waypoint on
# another way round where the map has one; one setting, chosen before the run. Result: the same 24 goals of 50 (0
# gained, 0 lost), 41 runs step for step the same: the spot is where the robot stands, so every plan pays alike.
# ... + blank ahead 5 (session 28): the same cost on a disc 0.5 m ahead of the spot along the heading the robot faced
# when the view went blank (stack.blank_ahead 0.5): the cells the blank view looked at, which a plan from the robot
# need not cross; the same cost and radius as blank cost 5, so only the disc's place differs; chosen before the run.
# Result: the same 24 goals (1 gained, 1 lost), 37 runs step for step the same; 10 runs still rock in place.
# ... + blank ahead 5 + held back (session 28): where the only actions that keep the shield's margin are held out
# by an undo (a corridor: forward alone), back up instead of taking the undone step again at once
# (shield.held_back), so a turn and the next plan (blank ahead) can take another way; chosen before the run.
# Selection only: the test split waits for the winner (evaluation/safenav-budget.yaml).
name: flat-val
dataset: data/pointnav-safenav
split: val
episodes_per_scene: 10
trials: 1
methods:
  - {name: BC-labels-more, planner: policy, checkpoint: policies/trained/bc-labels-more/policy.pt, train_config: policies/bc-labels-more.yaml, deterministic: true, learning: true}
  - {name: Flat-DAgger, planner: policy, checkpoint: policies/trained/flat-dagger/policy.pt, train_config: policies/flat-dagger.yaml, deterministic: true, learning: true}
  - {name: Flat-CA, planner: policy, checkpoint: policies/trained/flat-ca/policy.pt, train_config: policies/flat-ca.yaml, deterministic: true, learning: true}
  - {name: Flat-DAgger th_points 500, planner: policy, checkpoint: policies/trained/flat-dagger/policy.pt, train_config: policies/flat-dagger.yaml, deterministic: true, learning: true, switch: {th_points: 500}}
  - {name: Flat-DAgger CA-back, planner: policy, checkpoint: policies/trained/flat-dagger-ca-back/policy.pt, train_config: policies/flat-dagger-ca-back.yaml, deterministic: true, learning: true}
  - {name: Flat-PPO, planner: policy, checkpoint: policies/trained/flat-ppo/policy.pt, train_config: policies/flat-ppo.yaml, deterministic: true, learning: true}
  - {name: Flat-PPO-seen, planner: policy, checkpoint: policies/trained/flat-ppo-seen/policy.pt, train_config: policies/flat-ppo-seen.yaml, deterministic: true, learning: true}
  - {name: Flat-PPO + shield 8, planner: policy, checkpoint: policies/trained/flat-ppo/policy.pt, train_config: policies/flat-ppo.yaml, deterministic: true, learning: true, shield: {enabled: true, margin: 0.02, steps: 8}}
  - {name: BC-labels-more + shield 8, planner: policy, checkpoint: policies/trained/bc-labels-more/policy.pt, train_config: policies/bc-labels-more.yaml, deterministic: true, learning: true, shield: {enabled: true, margin: 0.02, steps: 8}}
  - {name: Flat-PPO + shield 8 + view 280, planner: policy, checkpoint: policies/trained/flat-ppo/policy.pt, train_config: policies/flat-ppo.yaml, deterministic: true, learning: true, shield: {enabled: true, margin: 0.02, steps: 8, view_points: 280, view_steps: 2}}
  - {name: Flat-PPO-seen-long + shield 8, planner: policy, checkpoint: policies/trained/flat-ppo-seen-long/policy.pt, train_config: policies/flat-ppo-seen-long.yaml, deterministic: true, learning: true, shield: {enabled: true, margin: 0.02, steps: 8}}
  - {name: View planner, planner: view}
  - {name: Flat-PPO-seen-long-57 + shield 8, planner: policy, checkpoint: policies/trained/flat-ppo-seen-long-57/policy.pt, train_config: policies/flat-ppo-seen-long.yaml, deterministic: true, learning: true, shield: {enabled: true, margin: 0.02, steps: 8}}
  - {name: Flat-PPO-seen-long + shield 8 + clearance 3, planner: policy, checkpoint: policies/trained/flat-ppo-seen-long/policy.pt, train_config: policies/flat-ppo-seen-long.yaml, deterministic: true, learning: true, shield: {enabled: true, margin: 0.02, steps: 8}, stack: {clearance_cost: 3.0, clearance_band: 0.5}}
  - {name: Flat-PPO-seen-long + shield 8 + undo 280, planner: policy, checkpoint: policies/trained/flat-ppo-seen-long/policy.pt, train_config: policies/flat-ppo-seen-long.yaml, deterministic: true, learning: true, shield: {enabled: true, margin: 0.02, steps: 8, undo_blank: 280}}
  - {name: Flat-PPO-seen-long + shield 8 + undo 280 + most steps, planner: policy, checkpoint: policies/trained/flat-ppo-seen-long/policy.pt, train_config: policies/flat-ppo-seen-long.yaml, deterministic: true, learning: true, shield: {enabled: true, margin: 0.02, steps: 8, undo_blank: 280, trapped: most_steps}}
  - {name: Flat-PPO-seen-long + shield 8 + undo 280 + most steps + escape, planner: policy, checkpoint: policies/trained/flat-ppo-seen-long/policy.pt, train_config: policies/flat-ppo-seen-long.yaml, deterministic: true, learning: true, shield: {enabled: true, margin: 0.02, steps: 8, undo_blank: 280, trapped: most_steps, escape: true}}
  - {name: Flat-PPO-seen-long + shield 8 + undo 280 + most steps + escape + undo forward, planner: policy, checkpoint: policies/trained/flat-ppo-seen-long/policy.pt, train_config: policies/flat-ppo-seen-long.yaml, deterministic: true, learning: true, shield: {enabled: true, margin: 0.02, steps: 8, undo_blank: 280, trapped: most_steps, escape: true, undo_forward: true}}
  - {name: Flat-PPO-seen-long + shield 8 + undo 280 + most steps + escape + undo forward + blank cost 5, planner: policy, checkpoint: policies/trained/flat-ppo-seen-long/policy.pt, train_config: policies/flat-ppo-seen-long.yaml, deterministic: true, learning: true, shield: {enabled: true, margin: 0.02, steps: 8, undo_blank: 280, trapped: most_steps, escape: true, undo_forward: true}, stack: {blank_cost: 5.0, blank_radius: 0.3}}
  - {name: Flat-PPO-seen-long + shield 8 + undo 280 + most steps + escape + undo forward + blank ahead 5, planner: policy, checkpoint: policies/trained/flat-ppo-seen-long/policy.pt, train_config: policies/flat-ppo-seen-long.yaml, deterministic: true, learning: true, shield: {enabled: true, margin: 0.02, steps: 8, undo_blank: 280, trapped: most_steps, escape: true, undo_forward: true}, stack: {blank_cost: 5.0, blank_radius: 0.3, blank_ahead: 0.5}}
  - {name: Flat-PPO-seen-long + shield 8 + undo 280 + most steps + escape + undo forward + blank ahead 5 + held back, planner: policy, checkpoint: policies/trained/flat-ppo-seen-long/policy.pt, train_config: policies/flat-ppo-seen-long.yaml, deterministic: true, learning: true, shield: {enabled: true, margin: 0.02, steps: 8, undo_blank: 280, trapped: most_steps, escape: true, undo_forward: true, held_back: true}, stack: {blank_cost: 5.0, blank_radius: 0.3, blank_ahead: 0.5}}
compare: [[BC-labels-more, Flat-DAgger], [BC-labels-more, Flat-CA], [Flat-DAgger, Flat-DAgger th_points 500], [Flat-DAgger, Flat-DAgger CA-back], [Flat-DAgger, Flat-PPO], [BC-labels-more, Flat-PPO], [Flat-PPO, Flat-PPO-seen], [Flat-PPO, Flat-PPO + shield 8], [BC-labels-more, Flat-PPO + shield 8], [BC-labels-more, BC-labels-more + shield 8], [Flat-PPO + shield 8, BC-labels-more + shield 8], [Flat-PPO + shield 8, Flat-PPO + shield 8 + view 280], [Flat-PPO + shield 8, Flat-PPO-seen-long + shield 8], [Flat-PPO-seen-long + shield 8, View planner], [Flat-PPO-seen-long + shield 8, Flat-PPO-seen-long-57 + shield 8], [Flat-PPO-seen-long + shield 8, Flat-PPO-seen-long + shield 8 + clearance 3], [Flat-PPO-seen-long + shield 8, Flat-PPO-seen-long + shield 8 + undo 280], [Flat-PPO-seen-long + shield 8 + undo 280, Flat-PPO-seen-long + shield 8 + undo 280 + most steps], [Flat-PPO-seen-long + shield 8 + undo 280, Flat-PPO-seen-long + shield 8 + undo 280 + most steps + escape], [Flat-PPO-seen-long + shield 8 + undo 280 + most steps + escape, Flat-PPO-seen-long + shield 8 + undo 280 + most steps + escape + undo forward], [Flat-PPO-seen-long + shield 8 + undo 280 + most steps + escape + undo forward, Flat-PPO-seen-long + shield 8 + undo 280 + most steps + escape + undo forward + blank cost 5], [Flat-PPO-seen-long + shield 8 + undo 280 + most steps + escape + undo forward, Flat-PPO-seen-long + shield 8 + undo 280 + most steps + escape + undo forward + blank ahead 5], [Flat-PPO-seen-long + shield 8 + undo 280 + most steps + escape + undo forward + blank ahead 5, Flat-PPO-seen-long + shield 8 + undo 280 + most steps + escape + undo forward + blank ahead 5 + held back]]
env: {max_episode_steps: 500}
stack: {pose: slam}
workers: 2
figure_episodes: 2
rerun_episodes: 0
