"""Unicycle motion with exact collision checks against the scene's obstacle footprints.

An action is integrated on its exact arc in sub-steps of at most 1 cm and 1 degree. The footprint
(a disc) is tested against every obstacle box at each sub-step; at the first contact the robot stops
at the last contact-free sub-step and the step reports a collision. The robot never slides along a
wall and never ends inside one (the simulator flaw the paper warns about).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from toolkit.scenes.spec import SceneSpec

MAX_SUBSTEP_M = 0.01
MAX_SUBSTEP_RAD = math.radians(1.0)


@dataclass(frozen=True)
class Pose2D:
    x: float
    y: float
    yaw: float


def integrate_arc(pose: Pose2D, v: float, omega: float, duration: float, n: int) -> np.ndarray:
    """Poses (n, 3) at the ends of ``n`` equal sub-steps of the constant-velocity arc."""
    t = duration * np.arange(1, n + 1) / n
    yaw = pose.yaw + omega * t
    if abs(omega) < 1e-9:
        x = pose.x + v * t * math.cos(pose.yaw)
        y = pose.y + v * t * math.sin(pose.yaw)
    else:
        x = pose.x + v / omega * (np.sin(yaw) - math.sin(pose.yaw))
        y = pose.y - v / omega * (np.cos(yaw) - math.cos(pose.yaw))
    return np.stack([x, y, yaw], axis=1)


class CollisionWorld:
    """Obstacle footprints (oriented rectangles) of a scene, for exact disc-vs-box tests."""

    def __init__(self, spec: SceneSpec, robot_height: float, boxes: list | None = None):
        """The footprints of the obstacles a robot of ``robot_height`` can touch, or of ``boxes`` (e.g. the
        posters, whose footprints a view's rays are cast against)."""
        boxes = spec.obstacles(robot_height) if boxes is None else boxes
        self.centers = np.array([b.center[:2] for b in boxes], float).reshape(-1, 2)
        self.half = np.array([b.half_size[:2] for b in boxes], float).reshape(-1, 2)
        yaw = np.array([b.yaw for b in boxes], float)
        self.cos, self.sin = np.cos(yaw), np.sin(yaw)
        self.names = [b.name for b in boxes]

    @classmethod
    def from_squares(cls, centers: np.ndarray, half: float) -> CollisionWorld:
        """Axis-aligned square footprints of half-side ``half`` at ``centers`` (n, 2): e.g. a map's occupied cells."""
        world = cls.__new__(cls)
        world.centers = np.asarray(centers, float).reshape(-1, 2)
        world.half = np.full_like(world.centers, half)
        world.cos, world.sin = np.ones(len(world.centers)), np.zeros(len(world.centers))
        world.names = [f"cell_{k}" for k in range(len(world.centers))]
        return world

    def _local(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Points (n, 2) in every box's frame: (n, boxes) coordinates along and across its yaw."""
        d = xy[:, None, :] - self.centers[None, :, :]
        return self.cos * d[..., 0] + self.sin * d[..., 1], -self.sin * d[..., 0] + self.cos * d[..., 1]

    def contains(self, xy: np.ndarray) -> np.ndarray:
        """(n, boxes) bool: whether each point lies within each footprint."""
        u, w = self._local(np.atleast_2d(xy))
        return (np.abs(u) <= self.half[:, 0]) & (np.abs(w) <= self.half[:, 1])

    def clearance(self, xy: np.ndarray) -> np.ndarray:
        """Distance from each point (n, 2) to the nearest obstacle footprint (0 inside one)."""
        xy = np.atleast_2d(xy)
        if len(self.centers) == 0:
            return np.full(len(xy), np.inf)
        u, w = self._local(xy)
        qx = np.maximum(np.abs(u) - self.half[:, 0], 0.0)
        qy = np.maximum(np.abs(w) - self.half[:, 1], 0.0)
        return np.hypot(qx, qy).min(axis=1)

    def ray_entries(self, x: float, y: float, angles: np.ndarray) -> np.ndarray:
        """(rays, boxes): the distance along each ray from (x, y) at world ``angles`` to where it enters each
        obstacle footprint (0 from inside one; inf where it misses): the slab test in every box's frame."""
        angles = np.asarray(angles, float)
        if len(self.centers) == 0:
            return np.full((len(angles), 0), np.inf)
        u0, w0 = self._local(np.array([[x, y]], float))  # (1, boxes)
        dx, dy = np.cos(angles)[:, None], np.sin(angles)[:, None]
        t_in = np.full((len(angles), len(self.centers)), -np.inf)
        t_out = np.full_like(t_in, np.inf)
        for o, d, h in (
            (u0, self.cos * dx + self.sin * dy, self.half[:, 0]),
            (w0, -self.sin * dx + self.cos * dy, self.half[:, 1]),
        ):
            with np.errstate(divide="ignore", invalid="ignore"):
                t1, t2 = (-h - o) / d, (h - o) / d
            parallel = d == 0
            inside = np.broadcast_to(np.abs(o) <= h, d.shape)
            lo = np.where(parallel, np.where(inside, -np.inf, np.inf), np.minimum(t1, t2))
            hi = np.where(parallel, np.where(inside, np.inf, -np.inf), np.maximum(t1, t2))
            t_in, t_out = np.maximum(t_in, lo), np.minimum(t_out, hi)
        t = np.maximum(t_in, 0.0)
        return np.where(t_out >= t, t, np.inf)

    def nearest_point(self, x: float, y: float) -> tuple[float, float, int]:
        """The nearest point of the nearest obstacle footprint to (x, y), and that obstacle's index."""
        u, w = self._local(np.array([[x, y]], float))
        u, w = u[0], w[0]
        cu, cw = np.clip(u, -self.half[:, 0], self.half[:, 0]), np.clip(w, -self.half[:, 1], self.half[:, 1])
        k = int(np.argmin(np.hypot(u - cu, w - cw)))
        px = self.centers[k, 0] + self.cos[k] * cu[k] - self.sin[k] * cw[k]
        py = self.centers[k, 1] + self.sin[k] * cu[k] + self.cos[k] * cw[k]
        return float(px), float(py), k

    def move(self, pose: Pose2D, v: float, omega: float, duration: float, radius: float) -> tuple[Pose2D, bool, float]:
        """Execute (v, omega) for ``duration``; returns (new pose, collided, distance travelled)."""
        n = max(1, math.ceil(abs(v) * duration / MAX_SUBSTEP_M), math.ceil(abs(omega) * duration / MAX_SUBSTEP_RAD))
        poses = integrate_arc(pose, v, omega, duration, n)
        hit = self.clearance(poses[:, :2]) < radius
        if hit.any():
            k = int(np.argmax(hit))
            end = poses[k - 1] if k > 0 else np.array([pose.x, pose.y, pose.yaw])
            travelled = abs(v) * duration * k / n
            return Pose2D(float(end[0]), float(end[1]), _wrap(end[2])), True, travelled
        end = poses[-1]
        return Pose2D(float(end[0]), float(end[1]), _wrap(end[2])), False, abs(v) * duration


def _wrap(a: float) -> float:
    return (float(a) + math.pi) % (2 * math.pi) - math.pi
