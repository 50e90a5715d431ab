# evaluation/curves-flat.yaml's runs and episodes with the held waypoint from A* on the map the robot has seen
# (world.waypoints: seen_map), as the navigation loop plans on its own map, where the runs trained with waypoints
# on the ground-truth path: how much of each curve survives the loop's waypoints (docs/policies.md); and PPO from
# scratch trained with them (policies/curve-ppo-seen.yaml, 240,000 steps).
name: curves-flat-seen
dataset: data/pointnav-safenav
split: val
runs:
  - {label: imitation only, run: runs/curve-imitation, config: policies/curve-imitation.yaml}
  - {label: imitation + DAgger, run: runs/curve-dagger, config: policies/curve-dagger.yaml}
  - {label: imitation + PPO, run: runs/curve-ppo, config: policies/curve-ppo.yaml}
  - {label: PPO from scratch, run: runs/curve-ppo-scratch, config: policies/curve-ppo-scratch.yaml}
  - {label: PPO from scratch continued, run: runs/curve-ppo-scratch-long, config: policies/curve-ppo-scratch-long.yaml, compare: false}
  - {label: PPO from scratch on seen-map waypoints, run: runs/curve-ppo-seen, config: policies/curve-ppo-seen.yaml}
max_steps: 500
world: {lost_share: 0.1, lost_steps: 2, waypoints: seen_map}
workers: 2
