"""Safe-Nav toolkit: safe PointGoal navigation research (scenes, Nav-SLAM, planners, PPO modes, evaluation)."""

__version__ = "0.1.0"
