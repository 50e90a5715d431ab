"""Privileged experts: the mode experts that label any state, and the Safe expert planner.

They read the simulator's ground truth (pose, obstacle footprints, the scene's trackability map), never
only what the robot senses: they are teachers for imitation learning and upper bounds in evaluation,
labelled privileged in every table.
"""
