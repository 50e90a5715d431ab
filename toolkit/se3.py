"""SE(3) helpers: exponential map, inversion, quaternions (TUM order x y z w)."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation


def skew(w: np.ndarray) -> np.ndarray:
    return np.array([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]])


def exp_se3(xi: np.ndarray) -> np.ndarray:
    """4x4 transform of a twist ``xi = [omega, v]`` (rotation first, as in GTSAM)."""
    w, v = xi[:3], xi[3:]
    theta = np.linalg.norm(w)
    W = skew(w)
    if theta < 1e-9:
        R, V = np.eye(3) + W + 0.5 * W @ W, np.eye(3) + 0.5 * W
    else:
        a, b = np.sin(theta) / theta, (1 - np.cos(theta)) / theta**2
        c = (1 - a) / theta**2
        R = np.eye(3) + a * W + b * W @ W
        V = np.eye(3) + b * W + c * W @ W
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, V @ v
    return T


def orthonormalize(T: np.ndarray) -> np.ndarray:
    """The transform with its rotation block projected onto SO(3) (nearest rotation, SVD).

    Composing poses in floating point slowly leaves SO(3); ``inv`` (which uses R^T) then stops being
    the inverse, and the motion model ``T_last @ inv(T_prev) @ T_last`` amplifies the defect every
    frame until a pose scales the world by percents."""
    U, _, Vt = np.linalg.svd(T[:3, :3])
    out = T.copy()
    out[:3, :3] = U @ np.diag([1.0, 1.0, np.linalg.det(U @ Vt)]) @ Vt
    return out


def inv(T: np.ndarray) -> np.ndarray:
    Ti = np.eye(4)
    Ti[:3, :3] = T[:3, :3].T
    Ti[:3, 3] = -T[:3, :3].T @ T[:3, 3]
    return Ti


def transform(T: np.ndarray, p: np.ndarray) -> np.ndarray:
    """Apply a 4x4 transform to points (n, 3)."""
    return p @ T[:3, :3].T + T[:3, 3]


def to_tum(T: np.ndarray) -> list[float]:
    """[tx, ty, tz, qx, qy, qz, qw] of a pose."""
    q = Rotation.from_matrix(T[:3, :3]).as_quat()  # x y z w
    return [*T[:3, 3].tolist(), *q.tolist()]


def from_tum(values: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    T[:3, 3] = values[:3]
    T[:3, :3] = Rotation.from_quat(values[3:7]).as_matrix()
    return T


def rotation_angle(R: np.ndarray) -> float:
    """Angle (rad) of a rotation matrix."""
    return float(np.arccos(np.clip((np.trace(R) - 1) / 2, -1.0, 1.0)))
