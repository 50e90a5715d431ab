"""The oracle: follows the shortest path on the ground-truth grid with ground-truth pose.

It is the upper bound of the evaluation and the data-collection driver. Each step it descends the
goal's distance field from the robot's cell, pulls the path taut, and steers towards the point
``lookahead`` metres along it with the paper's discrete actions.
"""

from __future__ import annotations

import math

import numpy as np

from toolkit.episodes.geodesic import GridGraph, string_pull
from toolkit.geometry import wrap_angle
from toolkit.scenes.occupancy import OccupancyGrid
from toolkit.sim.robot import Action, RobotConfig


def descend(dist: np.ndarray, start: tuple[int, int], max_len: int = 100_000) -> list[tuple[int, int]]:
    """Cells from ``start`` down the distance field ``dist`` to its zero (the source)."""
    rows, cols = dist.shape
    path = [start]
    r, c = start
    for _ in range(max_len):
        if dist[r, c] == 0:
            break
        best, best_rc = dist[r, c], None
        for dr in (-1, 0, 1):
            for dc in (-1, 0, 1):
                rr, cc = r + dr, c + dc
                if (dr or dc) and 0 <= rr < rows and 0 <= cc < cols and dist[rr, cc] < best:
                    best, best_rc = dist[rr, cc], (rr, cc)
        if best_rc is None:
            break
        r, c = best_rc
        path.append(best_rc)
    return path


def point_along(points: np.ndarray, distance: float) -> np.ndarray:
    """The point ``distance`` metres along a polyline (its end if shorter)."""
    for a, b in zip(points[:-1], points[1:], strict=True):
        seg = float(np.linalg.norm(b - a))
        if seg >= distance:
            return a + (b - a) * (distance / max(seg, 1e-9))
        distance -= seg
    return points[-1]


class Oracle:
    """Shortest-path follower on the ground-truth map (reads ground-truth pose: evaluation only)."""

    def __init__(self, gt_map: OccupancyGrid, robot: RobotConfig, goal_xy: tuple[float, float], lookahead: float = 0.3):
        self.map, self.robot, self.goal, self.lookahead = gt_map, robot, np.asarray(goal_xy, float), lookahead
        self.mask = gt_map.navigable(robot.radius + 0.02)
        self.dist, _ = GridGraph.from_mask(self.mask).distances_from(gt_map.world_to_cell(*goal_xy))

    def path(self, x: float, y: float) -> np.ndarray:
        """Taut path (world xy, metres) from (x, y) to the goal."""
        cell = self.map.world_to_cell(x, y)
        if not self.map.in_bounds(*cell) or not np.isfinite(self.dist[cell]):
            return np.array([[x, y], self.goal])
        cells = string_pull(self.mask, descend(self.dist, cell))
        pts = np.array([self.map.cell_to_world(r, c) for r, c in cells], float)
        return np.vstack([[x, y], pts[1:], self.goal]) if len(pts) > 1 else np.array([[x, y], self.goal])

    def act(self, x: float, y: float, yaw: float) -> Action:
        target = point_along(self.path(x, y), self.lookahead)
        angle = float(wrap_angle(math.atan2(target[1] - y, target[0] - x) - yaw))
        half_turn = math.radians(self.robot.omega_deg) / 2
        if angle > half_turn:
            return Action.TURN_LEFT
        if angle < -half_turn:
            return Action.TURN_RIGHT
        return Action.FORWARD
