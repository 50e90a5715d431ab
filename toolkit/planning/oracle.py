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
from toolkit.planning.local import LocalPlanner, LocalPlannerInput
from toolkit.planning.path import point_along
from toolkit.robot import Action, RobotConfig
from toolkit.scenes.occupancy import OccupancyGrid
from toolkit.sim.kinematics import CollisionWorld, Pose2D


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


def steer_order(x: float, y: float, yaw: float, target, omega_deg: float) -> list[Action]:
    """The discrete actions in order of preference for heading to ``target`` (world xy): forward when
    within half a turn step of facing it, else the turn towards it; then the other turn, then backing up."""
    angle = float(wrap_angle(math.atan2(target[1] - y, target[0] - x) - yaw))
    toward = Action.TURN_LEFT if angle > 0 else Action.TURN_RIGHT
    away = Action.TURN_RIGHT if angle > 0 else Action.TURN_LEFT
    if abs(angle) > math.radians(omega_deg) / 2:
        return [toward, away, Action.BACKWARD]
    return [Action.FORWARD, toward, away, Action.BACKWARD]


STUCK_STEPS = 12  # moved less than 0.1 m in this many steps: stuck
BACKUP_STEPS = 3


class Oracle:
    """Shortest-path follower on the ground-truth map (reads ground-truth pose: evaluation only).

    The path keeps ``margin`` metres of extra clearance where the map allows it (falling back to 2 cm
    in tight spots), and with a :class:`CollisionWorld` the oracle never picks an action that would
    collide: it tries the preferred action, then the other turn, then backing up.
    """

    def __init__(
        self,
        gt_map: OccupancyGrid,
        robot: RobotConfig,
        goal_xy: tuple[float, float],
        collision: CollisionWorld | None = None,
        lookahead: float = 0.3,
        margin: float = 0.1,
    ):
        self.map, self.robot, self.goal, self.lookahead = gt_map, robot, np.asarray(goal_xy, float), lookahead
        self.collision = collision
        self._history: list[tuple[float, float]] = []
        self._backing = 0
        goal_cell = gt_map.world_to_cell(*goal_xy)
        self.fields = []
        for m in (margin, 0.02):
            mask = gt_map.navigable(robot.radius + m)
            mask[goal_cell] = True
            self.fields.append((mask, GridGraph.from_mask(mask).distances_from(goal_cell)[0]))

    def path(self, x: float, y: float) -> np.ndarray:
        """Taut path (world xy, metres) from (x, y) to the goal."""
        cell = self.map.world_to_cell(x, y)
        for mask, dist in self.fields:
            if self.map.in_bounds(*cell) and np.isfinite(dist[cell]):
                cells = string_pull(mask, descend(dist, cell))
                pts = np.array([self.map.cell_to_world(r, c) for r, c in cells], float)
                return np.vstack([[x, y], pts[1:], self.goal])
        return np.array([[x, y], self.goal])

    def act(self, x: float, y: float, yaw: float) -> Action:
        # stuck (e.g. the turn needed at a door jamb keeps failing): back up a few steps to make room
        self._history.append((x, y))
        if self._backing:
            self._backing -= 1
            if self._free(x, y, yaw, Action.BACKWARD):
                return Action.BACKWARD
        if (
            len(self._history) >= STUCK_STEPS
            and np.hypot(*np.subtract(self._history[-1], self._history[-STUCK_STEPS])) < 0.1
        ):
            self._history.clear()
            self._backing = BACKUP_STEPS - 1
            if self._free(x, y, yaw, Action.BACKWARD):
                return Action.BACKWARD
        order = steer_order(x, y, yaw, point_along(self.path(x, y), self.lookahead), self.robot.omega_deg)
        if self.collision is None:
            return order[0]
        for action in order:
            if self._free(x, y, yaw, action):
                return action
        return order[0]

    def _free(self, x: float, y: float, yaw: float, action: Action) -> bool:
        if self.collision is None:
            return True
        v, w = self.robot.velocities(action)
        return not self.collision.move(Pose2D(x, y, yaw), v, w, self.robot.action_duration, self.robot.radius)[1]


class OraclePlanner(LocalPlanner):
    """The oracle behind the local-planner interface: it ignores the waypoint and reads the env's
    ground-truth pose (an upper bound by definition)."""

    def __init__(self, env):
        self.env = env
        self.oracle: Oracle | None = None

    def reset(self) -> None:  # after env.reset: the episode's goal is known
        base = self.env.unwrapped
        self.oracle = Oracle(base.gt_map, base.cfg.robot, base.episode.goal.position[:2], base.collision_world)

    def act(self, inp: LocalPlannerInput) -> Action:
        p = self.env.unwrapped.pose
        return self.oracle.act(p.x, p.y, p.yaw)
