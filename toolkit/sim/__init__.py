"""The simulated robot: SAPIEN/ManiSkill3 rendering of a SceneSpec, kinematics, collisions, the env."""

# What an episode renders and how the robot moves, as a number: bump it with any change to either, so that
# results made before it (evaluation parts) are rerun instead of reused. 2: surfaces nearer than the
# depth range render (the near clipping plane moved from 0.1 m to 1 cm; they read 0.1 m in depth).
SIM_REVISION = 2
