"""Planning: the ground-truth oracle now; A* on the SLAM map, waypoints and DWA build on the same grid tools."""
