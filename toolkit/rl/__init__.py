"""PPO local-planner policies: the paper's three movement modes, their networks, rewards and training."""
