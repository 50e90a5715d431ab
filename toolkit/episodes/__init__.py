"""PointGoal episodes: geodesic distances on the ground-truth grid, habitat-style sampling, PointNav-v1 files."""
