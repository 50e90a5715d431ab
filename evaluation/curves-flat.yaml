# The learning curves of docs/policies.md: imitation only, imitation + DAgger, imitation + PPO and the paper's PPO
# from scratch, at one budget of 60,000 environment steps, each kept checkpoint (every 7,500 steps) driving the
# 100 val episodes (5 apartments never trained on) in the flat world the runs trained in (texture share below 0.1
# for 2 steps loses the track), most likely action, 500 steps. Train the runs first, in this order:
#   safenav train policies/curve-imitation.yaml      # ~17 min on 2 cores
#   safenav train policies/curve-dagger.yaml         # ~35 min (the experts label the clone's slower states)
#   safenav train policies/curve-ppo.yaml            # continues curve-imitation's 30,000-step checkpoint; ~1 min
#   safenav train policies/curve-ppo-scratch.yaml    # ~2 min
#   safenav train policies/curve-ppo-scratch-long.yaml   # that run continued to 300,000 steps (the curves only); ~10 min
# then `safenav curves evaluation/curves-flat.yaml` (a rerun evaluates only new or changed checkpoints).
name: curves-flat
dataset: data/pointnav-safenav
split: val
runs:
  - {label: imitation only, run: runs/curve-imitation, config: policies/curve-imitation.yaml}
  - {label: imitation + DAgger, run: runs/curve-dagger, config: policies/curve-dagger.yaml}
  - {label: imitation + PPO, run: runs/curve-ppo, config: policies/curve-ppo.yaml}
  - {label: PPO from scratch, run: runs/curve-ppo-scratch, config: policies/curve-ppo-scratch.yaml}
  - {label: PPO from scratch continued, run: runs/curve-ppo-scratch-long, config: policies/curve-ppo-scratch-long.yaml, compare: false}
max_steps: 500
world: {lost_share: 0.1, lost_steps: 2}
workers: 2
