"""Where a collision came from: the bearing of the contact point and whether the camera had seen it.

For a run that ended in a collision, the contact point is the nearest point of the nearest obstacle
footprint to the final position. Its bearing is taken from the heading of the last step, and the camera
is said to have had it in view at an earlier pose when it lies within the horizontal field of view,
beyond the near plane, above the lower edge of the view (a box lower than the camera is seen from
farther away), and the scene's ground-truth occupancy grid has no occupied cell on the line of sight.
Headings come from the recorded positions: the chord of each step (exact for a constant-curvature
arc at its midpoint, so within half a step's turn). An obstacle outside the view at contact that had
been in view before is one the robot's own map could have remembered (``observation.map_rays``).
"""

from __future__ import annotations

import math

import numpy as np

from toolkit.geometry import wrap_angle
from toolkit.robot import RobotConfig
from toolkit.scenes.occupancy import OccupancyGrid
from toolkit.scenes.spec import SceneSpec
from toolkit.sim.kinematics import CollisionWorld


def _headings(xy: np.ndarray) -> np.ndarray:
    """Per position, the direction of the step that leaves it (the last one: of the step that reached it)."""
    d = np.diff(xy, axis=0)
    if len(d) == 0:
        return np.zeros(len(xy))
    yaw = np.arctan2(d[:, 1], d[:, 0])
    return np.concatenate([yaw, yaw[-1:]])


class CollisionGeometry:
    """Contact bearings and earlier views of the collisions in one scene."""

    def __init__(self, spec: SceneSpec, grid: OccupancyGrid, robot: RobotConfig):
        self.world = CollisionWorld(spec, robot.height)
        self.tops = np.array([b.z_range[1] for b in spec.obstacles(robot.height)], float)
        self.grid, self.robot = grid, robot
        cam = robot.camera
        self.half_hfov = math.radians(cam.hfov_deg) / 2
        self.half_vfov = math.atan(math.tan(self.half_hfov) * cam.height / cam.width)

    def in_view(self, pose: tuple[float, float, float], point: tuple[float, float], top: float) -> bool:
        """Whether the camera at base ``pose`` sees the obstacle point (footprint ``point``, box top ``top``)."""
        x, y, yaw = pose
        cam = self.robot.camera
        cx, cy = x + cam.mount_forward * math.cos(yaw), y + cam.mount_forward * math.sin(yaw)
        dx, dy = point[0] - cx, point[1] - cy
        dist = math.hypot(dx, dy)
        if dist < 0.1 or abs(wrap_angle(math.atan2(dy, dx) - yaw)) > self.half_hfov:
            return False
        if top < cam.mount_height and dist < (cam.mount_height - top) / math.tan(self.half_vfov):
            return False
        res = self.grid.resolution
        for s in np.arange(res / 2, dist - 1.5 * res, res / 2):  # the point's own cells are occupied
            r, c = self.grid.world_to_cell(cx + dx * s / dist, cy + dy * s / dist)
            if self.grid.in_bounds(r, c) and self.grid.occupied[r, c]:
                return False
        return True

    def of_run(self, row: dict) -> dict:
        """Bearing of the contact (deg, counter-clockwise from the heading), whether it lay outside the view,
        and the steps since the camera last had it in view (None: never)."""
        xy = np.asarray(row["trajectory"], float)[:, :2]
        yaw = _headings(xy)
        px, py, k = self.world.nearest_point(*xy[-1])
        bearing = math.degrees(wrap_angle(math.atan2(py - xy[-1, 1], px - xy[-1, 0]) - yaw[-1]))
        seen = [j for j in range(len(xy) - 1) if self.in_view((*xy[j], yaw[j]), (px, py), self.tops[k])]
        return {
            "bearing_deg": round(bearing, 1),
            "outside_view": abs(bearing) > math.degrees(self.half_hfov),
            "steps_since_in_view": (len(xy) - 1 - seen[-1]) if seen else None,
            "obstacle": self.world.names[k],
        }


def collision_summary(geometry: list[dict]) -> dict:
    """Counts over some collisions' :meth:`CollisionGeometry.of_run` results."""
    since = [g["steps_since_in_view"] for g in geometry if g["steps_since_in_view"] is not None]
    return {
        "outside_view": sum(g["outside_view"] for g in geometry),
        "seen_before": len(since),
        "outside_view_seen_before": sum(g["outside_view"] and g["steps_since_in_view"] is not None for g in geometry),
        "median_steps_since_in_view": float(np.median(since)) if since else None,
    }
