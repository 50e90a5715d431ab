# Two short oracle episodes of the demo scenes with Nav-SLAM on (`make demo` generates data/demo).
name: record-demo
dataset: data/demo
split: test
max_episodes: 2
output_dir: data/record-demo
planner: oracle
slam: true
workers: 2
env: {max_episode_steps: 120}
