# DWA with Nav-SLAM in the loop on the demo dataset's test episodes (`make demo` generates it).
dataset: data/demo
split: test
planner: dwa
stack: {pose: slam}
out_dir: out/navigate-demo
max_episodes: 2
