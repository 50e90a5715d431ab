"""Paths as polylines: the local waypoint ``d_s`` metres ahead (paper: 0.6 m) and its relative position."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from toolkit.geometry import relative_distance_angle

WAYPOINT_DISTANCE = 0.6  # d_s, paper "Global planner module"


def point_along(points: np.ndarray, distance: float) -> np.ndarray:
    """The point ``distance`` metres along a polyline (its end if the polyline is shorter)."""
    for a, b in zip(points[:-1], points[1:], strict=True):
        seg = float(np.linalg.norm(b - a))
        if seg >= distance:
            return a + (b - a) * (distance / max(seg, 1e-9))
        distance -= seg
    return points[-1]


@dataclass
class Waypoint:
    xy: np.ndarray  # world (map) frame, metres
    distance: float  # o_dis, eq. 5
    angle: float  # o_angle, eq. 6 (left positive, [-pi, pi))
    is_goal: bool


def local_waypoint(
    path: np.ndarray, x: float, y: float, yaw: float, goal_xy, d_s: float = WAYPOINT_DISTANCE
) -> Waypoint:
    """The point ``d_s`` along the path from the robot, or the goal itself when it is nearer (eq. 5-6)."""
    goal = np.asarray(goal_xy, float)[:2]
    if np.hypot(*(goal - (x, y))) <= d_s or path is None or len(path) < 2:
        target, is_goal = goal, True
    else:
        target = point_along(np.vstack([[x, y], path[1:]]), d_s)
        is_goal = bool(np.allclose(target, path[-1]))
    dist, angle = relative_distance_angle(x, y, yaw, float(target[0]), float(target[1]))
    return Waypoint(np.asarray(target, float), dist, angle, is_goal)
