"""Small rigid-body helpers. Conventions: z up, metres, radians; transforms are named ``T_<to>_<from>``."""

from __future__ import annotations

import math

import numpy as np

# Camera link (SAPIEN: x forward, y left, z up) -> optical frame (x right, y down, z forward).
R_LINK_OPTICAL = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])


def wrap_angle(a: float | np.ndarray) -> float | np.ndarray:
    """Wrap an angle (or array of angles) to [-pi, pi)."""
    return (
        (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi
        if isinstance(a, np.ndarray)
        else ((a + math.pi) % (2 * math.pi) - math.pi)
    )


def yaw_to_quat_xyzw(yaw: float) -> list[float]:
    """Quaternion [x, y, z, w] of a rotation by ``yaw`` about the world z axis."""
    return [0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2)]


def yaw_to_quat_wxyz(yaw: float) -> list[float]:
    """Quaternion [w, x, y, z] (SAPIEN's order) of a rotation by ``yaw`` about z."""
    return [math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)]


def quat_xyzw_to_yaw(q: list[float] | np.ndarray) -> float:
    """Yaw of a quaternion [x, y, z, w] (assumed to rotate about z only)."""
    x, y, z, w = q
    return math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))


def se2_to_matrix(x: float, y: float, yaw: float, z: float = 0.0) -> np.ndarray:
    """4x4 homogeneous transform of a planar pose lifted to height ``z``."""
    c, s = math.cos(yaw), math.sin(yaw)
    T = np.eye(4)
    T[:2, :2] = [[c, -s], [s, c]]
    T[:3, 3] = [x, y, z]
    return T


def T_world_camera_from_base(T_world_base: np.ndarray, camera_height: float, forward: float = 0.0) -> np.ndarray:
    """Optical-frame camera pose for a camera ``camera_height`` above the base and ``forward`` ahead of its
    centre, looking along base +x."""
    T_base_optical = np.eye(4)
    T_base_optical[:3, :3] = R_LINK_OPTICAL
    T_base_optical[:3, 3] = (forward, 0.0, camera_height)
    return T_world_base @ T_base_optical


def relative_distance_angle(x: float, y: float, yaw: float, target_x: float, target_y: float) -> tuple[float, float]:
    """Distance and bearing of a target in the robot frame (paper eq. 5-6).

    Returns ``(o_dis, o_angle)`` with ``o_angle`` in [-pi, pi), positive when the target is to the
    robot's left. Eq. 6 writes heading minus bearing; we use bearing minus heading (habitat's PointGoal
    sign), which is the same information with the opposite sign (see docs/env.md).
    """
    dx, dy = target_x - x, target_y - y
    return math.hypot(dx, dy), float(wrap_angle(math.atan2(dy, dx) - yaw))
