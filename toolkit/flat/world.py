"""A simulator without a renderer for the geometric modes: the robot's exact kinematics among a scene's
obstacle footprints, its depth range scan cast against them, and the map of what it has seen.

Everything the scan-reading networks (:mod:`toolkit.rl.scan`) take as input is made here from the scene's
geometry: the scan (the camera's rays against the footprints, with its vertical view: a box whose visible
part does not reach between the floor band and the robot's height is not seen), the nav-map rays
(:mod:`toolkit.rl.map_rays`) on a map of the obstacle points the scan has hit so far, and d_min (the depth
along the optical axis of the nearest obstacle in view) for the paper's switching. A step costs well under
a millisecond, against ~100 ms with rendering and Nav-SLAM.
"""

from __future__ import annotations

import math

import numpy as np

from toolkit.planning.local import NavMapView
from toolkit.rl.map_rays import OCCUPIED, MapRaysConfig, map_rays
from toolkit.rl.scan import ScanConfig, bin_bearings
from toolkit.robot import Action, RobotConfig
from toolkit.scenes.occupancy import OccupancyGrid
from toolkit.scenes.spec import SceneSpec
from toolkit.sim.kinematics import CollisionWorld, Pose2D

RAYS_PER_BIN = 3  # sub-rays cast per scan bin (the scan keeps their minimum, as the pixels of a bin)
MAP_RAYS_PER_DEG = 1.0  # rays that mark seen obstacle points on the map, per degree of view


class FlatWorld:
    """One scene: obstacle boxes (footprints and heights), the robot, and the map it has seen."""

    def __init__(self, spec: SceneSpec, robot: RobotConfig, grid: OccupancyGrid):
        self.spec, self.robot, self.grid = spec, robot, grid
        self.collision = CollisionWorld(spec, robot.height)
        boxes = spec.obstacles(robot.height)
        self.z = np.array([b.z_range for b in boxes], float).reshape(-1, 2)
        cam = robot.camera
        self.tan_v = (cam.height / 2) / cam.fx  # tangent of half the vertical field of view
        self.seen = np.full(grid.shape, -1, np.int8)

    def reset_map(self) -> None:
        self.seen[:] = -1

    def camera_xy(self, pose: Pose2D) -> tuple[float, float]:
        f = self.robot.camera.mount_forward
        return pose.x + f * math.cos(pose.yaw), pose.y + f * math.sin(pose.yaw)

    def cast(self, x: float, y: float, angles: np.ndarray, band: tuple[float, float], max_range: float) -> np.ndarray:
        """Per ray from (x, y) at world ``angles``: the distance to the first box the camera sees there within
        the height ``band`` (``max_range`` where none)."""
        t = self.collision.ray_entries(x, y, angles)
        if t.shape[1] == 0:
            return np.full(len(angles), max_range)
        hit = np.isfinite(t)
        # seen: the box's part within the height band reaches into the view's vertical extent at distance t
        h0 = self.robot.camera.mount_height
        low, high = np.maximum(self.z[:, 0], band[0]), np.minimum(self.z[:, 1], band[1])
        view_low, view_high = h0 - t * self.tan_v, h0 + t * self.tan_v
        seen = hit & (low < high) & (high > view_low) & (low < view_high)
        d = np.where(seen, t, np.inf).min(axis=1)
        return np.minimum(d, max_range)

    def scan(self, pose: Pose2D, cfg: ScanConfig) -> np.ndarray:
        """(bins,) in [0, 1]: :func:`toolkit.rl.scan.depth_scan` of the view at ``pose``."""
        cam = self.robot.camera
        half_bin = math.radians(cam.hfov_deg) / cfg.bins / 2
        offsets = np.linspace(-half_bin, half_bin, RAYS_PER_BIN + 2)[1:-1]
        angles = pose.yaw + (bin_bearings(cam, cfg.bins)[:, None] + offsets[None]).ravel()
        x, y = self.camera_xy(pose)
        d = self.cast(x, y, angles, (cfg.min_height, self.robot.height), cfg.range_m)
        return (d.reshape(cfg.bins, RAYS_PER_BIN).min(axis=1) / cfg.range_m).astype(np.float32)

    def d_min(self, pose: Pose2D, far: float) -> float:
        """The depth image's minimum (along the optical axis) over the obstacles in view, ``far`` where none."""
        return self.depth_stats(pose, far)[0]

    def depth_stats(self, pose: Pose2D, far: float) -> tuple[float, float]:
        """(d_min, d_avg) of the view at ``pose`` along the optical axis, over 33 bearings of the obstacles'
        depth (``far`` where none): d_avg is the mean over bearings, not over the image's pixels (the floor
        is not cast), a stand-in for the average depth of the collision-avoidance reward (eq. 15)."""
        cam = self.robot.camera
        half = math.radians(cam.hfov_deg) / 2
        theta = np.linspace(-half, half, 33)
        x, y = self.camera_xy(pose)
        d = self.cast(x, y, pose.yaw + theta, (0.01, 10.0), far) * np.cos(theta)
        return float(d.min()), float(d.mean())

    def observe(self, pose: Pose2D, max_range: float = 3.0) -> None:
        """Mark the obstacle points in view (within ``max_range``) as occupied on the seen map."""
        cam = self.robot.camera
        half = math.radians(cam.hfov_deg) / 2
        angles = pose.yaw + np.linspace(-half, half, max(2, int(cam.hfov_deg * MAP_RAYS_PER_DEG)))
        x, y = self.camera_xy(pose)
        d = self.cast(x, y, angles, (0.05, self.robot.height), max_range + 1.0)
        keep = d < max_range
        # a hair beyond the surface, inside the box: the cell the depth point lands in
        px, py = x + (d[keep] + 0.01) * np.cos(angles[keep]), y + (d[keep] + 0.01) * np.sin(angles[keep])
        g = self.grid
        rows = np.floor((py - g.origin[1]) / g.resolution).astype(int)
        cols = np.floor((px - g.origin[0]) / g.resolution).astype(int)
        ok = (rows >= 0) & (rows < g.shape[0]) & (cols >= 0) & (cols < g.shape[1])
        self.seen[rows[ok], cols[ok]] = OCCUPIED

    def rays(self, pose: Pose2D, cfg: MapRaysConfig) -> np.ndarray:
        """:func:`toolkit.rl.map_rays.map_rays` on the seen map (a window around the robot)."""
        g = self.grid
        n = int(math.ceil(cfg.range_m / g.resolution)) + 2
        r, c = g.world_to_cell(pose.x, pose.y)
        r0, c0 = max(r - n, 0), max(c - n, 0)
        window = self.seen[r0 : r + n + 1, c0 : c + n + 1]
        origin = (g.origin[0] + c0 * g.resolution, g.origin[1] + r0 * g.resolution)
        return map_rays(NavMapView(window, origin, g.resolution), (pose.x, pose.y, pose.yaw), cfg)

    def step(self, pose: Pose2D, action: Action) -> tuple[Pose2D, bool]:
        """The pose after ``action`` and whether the body hit an obstacle (it stops at the contact)."""
        v, w = self.robot.velocities(action)
        new, hit, _ = self.collision.move(pose, v, w, self.robot.action_duration, self.robot.radius)
        return new, hit
