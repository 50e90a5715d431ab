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
from toolkit.rl.map_rays import FREE, OCCUPIED, MapRaysConfig, map_rays
from toolkit.rl.scan import ScanConfig, bin_bearings
from toolkit.robot import Action, RobotConfig
from toolkit.scenes.occupancy import OccupancyGrid
from toolkit.scenes.spec import Role, SceneSpec
from toolkit.sim.kinematics import CollisionWorld, Pose2D

POSTER_PROUD = 0.05  # m: a poster's face is at most this far in front of the wall it hangs on
FLOOR_SAMPLE_MAX = 3.0  # m: the floor point judged lies between the view's lower edge and this (or the surface)
RAYS_PER_BIN = 3  # sub-rays cast per scan bin (the scan keeps their minimum, as the pixels of a bin)
MAP_RAYS_PER_DEG = 1.0  # rays that mark seen obstacle points on the map, per degree of view


class FlatWorld:
    """One scene: obstacle boxes (footprints and heights), the robot, and the map it has seen."""

    def __init__(self, spec: SceneSpec, robot: RobotConfig, grid: OccupancyGrid):
        self.spec, self.robot, self.grid = spec, robot, grid
        self.collision = CollisionWorld(spec, robot.height)
        boxes = spec.obstacles(robot.height)
        self.z = np.array([b.z_range for b in boxes], float).reshape(-1, 2)
        # what the texture bins read: which surfaces give ORB something (posters on walls, textured floors)
        self.textured = np.array([not spec.material(b.material).featureless for b in boxes], bool)
        posters = [b for b in spec.boxes if b.role is Role.POSTER]
        self.posters = CollisionWorld(spec, robot.height, posters)
        self.poster_z = np.array([b.z_range for b in posters], float).reshape(-1, 2)
        floors = [b for b in spec.boxes if b.role is Role.FLOOR]
        self.floors = CollisionWorld(spec, robot.height, floors)
        self.floor_textured = np.array([not spec.material(b.material).featureless for b in floors], bool)
        cam = robot.camera
        self.tan_v = (cam.height / 2) / cam.fx  # tangent of half the vertical field of view
        self.seen = np.full(grid.shape, -1, np.int8)

    def reset_map(self) -> None:
        self.seen[:] = -1

    def camera_xy(self, pose: Pose2D) -> tuple[float, float]:
        f = self.robot.camera.mount_forward
        return pose.x + f * math.cos(pose.yaw), pose.y + f * math.sin(pose.yaw)

    def _seen(self, t: np.ndarray, z: np.ndarray, band: tuple[float, float]) -> np.ndarray:
        """Ray entries ``t`` (rays, boxes) where the camera sees the box's part within the height ``band`` (it
        reaches into the view's vertical extent at that distance), inf elsewhere."""
        h0 = self.robot.camera.mount_height
        low, high = np.maximum(z[:, 0], band[0]), np.minimum(z[:, 1], band[1])
        view_low, view_high = h0 - t * self.tan_v, h0 + t * self.tan_v
        seen = np.isfinite(t) & (low < high) & (high > view_low) & (low < view_high)
        return np.where(seen, t, np.inf)

    def cast(self, x: float, y: float, angles: np.ndarray, band: tuple[float, float], max_range: float) -> np.ndarray:
        """Per ray from (x, y) at world ``angles``: the distance to the first box the camera sees there within
        the height ``band`` (``max_range`` where none)."""
        t = self.collision.ray_entries(x, y, angles)
        if t.shape[1] == 0:
            return np.full(len(angles), max_range)
        return np.minimum(self._seen(t, self.z, band).min(axis=1), max_range)

    def _scan_angles(self, pose: Pose2D, bins: int) -> np.ndarray:
        """World angles of the scan's sub-rays: ``RAYS_PER_BIN`` per bin, bin by bin."""
        half_bin = math.radians(self.robot.camera.hfov_deg) / bins / 2
        offsets = np.linspace(-half_bin, half_bin, RAYS_PER_BIN + 2)[1:-1]
        return pose.yaw + (bin_bearings(self.robot.camera, bins)[:, None] + offsets[None]).ravel()

    def scan(self, pose: Pose2D, cfg: ScanConfig) -> np.ndarray:
        """(bins,) in [0, 1]: :func:`toolkit.rl.scan.depth_scan` of the view at ``pose``."""
        x, y = self.camera_xy(pose)
        d = self.cast(x, y, self._scan_angles(pose, cfg.bins), (cfg.min_height, self.robot.height), cfg.range_m)
        return (d.reshape(cfg.bins, RAYS_PER_BIN).min(axis=1) / cfg.range_m).astype(np.float32)

    def texture(self, pose: Pose2D, cfg: ScanConfig) -> np.ndarray:
        """(bins,) in [0, 1], the flat stand-in for :func:`toolkit.rl.scan.keypoint_texture`: per bin, the share
        of its rays whose first surface seen (within the depth range) is textured, or a poster on it, or whose
        floor in view before it is (the floor shows below a surface farther than where the view's lower edge
        meets it)."""
        x, y = self.camera_xy(pose)
        angles = self._scan_angles(pose, cfg.bins)
        far = self.robot.camera.far
        t = self._seen(self.collision.ray_entries(x, y, angles), self.z, (0.01, 10.0))
        first = t.argmin(axis=1)
        t_first = t[np.arange(len(angles)), first]
        flag = self.textured[first] & (t_first < far)
        if len(self.poster_z):
            tp = self._seen(self.posters.ray_entries(x, y, angles), self.poster_z, (0.01, 10.0)).min(axis=1)
            flag |= (tp <= t_first + POSTER_PROUD) & (tp < far)
        if len(self.floor_textured):
            floor_near = self.robot.camera.mount_height / self.tan_v
            s = (floor_near + np.minimum(t_first, FLOOR_SAMPLE_MAX)) / 2  # a floor point in view, if any
            pts = np.stack([x + s * np.cos(angles), y + s * np.sin(angles)], 1)
            on_textured = (self.floors.contains(pts) & self.floor_textured).any(axis=1)
            flag |= (t_first > floor_near) & on_textured
        return flag.reshape(cfg.bins, RAYS_PER_BIN).mean(axis=1).astype(np.float32)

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
        """Mark the obstacle points in view (within ``max_range``) as occupied on the seen map, and the cells
        the rays crossed before them as free."""
        cam = self.robot.camera
        half = math.radians(cam.hfov_deg) / 2
        angles = pose.yaw + np.linspace(-half, half, max(2, int(cam.hfov_deg * MAP_RAYS_PER_DEG)))
        x, y = self.camera_xy(pose)
        d = self.cast(x, y, angles, (0.05, self.robot.height), max_range + 1.0)
        keep = d < max_range
        g = self.grid
        # the free space the rays crossed (short of the surface, up to max_range), as the SLAM's map carves it
        s = np.arange(0.0, max_range, g.resolution)
        reach = np.minimum(d, max_range)[:, None] - 2 * g.resolution
        inside = s[None, :] < reach
        fx = (x + s[None, :] * np.cos(angles)[:, None])[inside]
        fy = (y + s[None, :] * np.sin(angles)[:, None])[inside]
        self._mark(fx, fy, FREE, keep_occupied=True)
        # a hair beyond the surface, inside the box: the cell the depth point lands in
        px, py = x + (d[keep] + 0.01) * np.cos(angles[keep]), y + (d[keep] + 0.01) * np.sin(angles[keep])
        self._mark(px, py, OCCUPIED)

    def _mark(self, px: np.ndarray, py: np.ndarray, value: int, keep_occupied: bool = False) -> None:
        g = self.grid
        rows = np.floor((py - g.origin[1]) / g.resolution).astype(int)
        cols = np.floor((px - g.origin[0]) / g.resolution).astype(int)
        ok = (rows >= 0) & (rows < g.shape[0]) & (cols >= 0) & (cols < g.shape[1])
        rows, cols = rows[ok], cols[ok]
        if keep_occupied:
            free = self.seen[rows, cols] != OCCUPIED
            rows, cols = rows[free], cols[free]
        self.seen[rows, cols] = value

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


class FlatViews:
    """What the mode experts judge views by in the flat world (the part of
    :class:`toolkit.experts.lattice.ViewCounts` they read): a view's feature count stands in as its texture share
    (:meth:`FlatWorld.texture`) times ``full``, so the experts' ``blind`` of 150 features is a share of 0.15 at
    the default 1000; no step swaps the picture (nothing is rendered to compare)."""

    def __init__(self, world: FlatWorld, cfg: ScanConfig, full: float = 1000.0):
        self.world, self.cfg, self.full = world, cfg, full

    def render(self, x: float, y: float, yaw: float) -> float:
        return float(self.world.texture(Pose2D(x, y, yaw), self.cfg).mean()) * self.full

    def carried(self, pose: Pose2D, nxt: Pose2D) -> None:
        return None
