"""The simulated robot: SAPIEN/ManiSkill3 rendering of a SceneSpec, kinematics, collisions, the env."""
