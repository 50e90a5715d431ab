"""What the robot has seen of the texture around it, and the ORB features a view from any pose would find.

The view-aware planner (:mod:`toolkit.experts.viewplan`) needs, for poses the robot has not reached, how
many features its tracker would have there. The Safe expert renders those views (ground truth); a robot
can only remember. :class:`TextureMap` keeps, per 2D cell at the nav map's resolution,

* ``looks``: frames in which the cell was in view (a depth sample or a keypoint with depth landed in it),
* ``points``: the keypoints with depth (the tracker's features) that landed in it, over those frames,

so ``points / looks`` is how many features a frame finds on that cell: tens on a poster, 0 on a plain wall
the robot has looked at. Built from the robot's own frames only: its depth image, its keypoints with depth
and its estimated camera pose.

Every frame's depth also marks ``obstacles`` (a depth point within ``obstacle_band`` metres above the floor,
nearer than ``obstacle_range``) and the floor it sees (``floor``): :meth:`TextureMap.merged` lays them over
the nav map, which Nav-SLAM updates only at keyframes (up to 8 frames apart: an obstacle first seen two
steps before the robot reaches it is not on the nav map yet).

:meth:`TextureMap.predict` casts ``rays`` rays across the camera's horizontal field of view over the nav
map; each ray adds the density of every cell it crosses (each cell once per view) and stops at the first
occupied cell (the surface it sees) or at the first unknown one, which adds ``unknown_points``: what a ray
into space the robot has never seen is worth (0: nothing is counted on that was not seen).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from toolkit.planning.astar import FREE, OCCUPIED, UNKNOWN
from toolkit.planning.local import NavMapView
from toolkit.se3 import transform
from toolkit.slam.camera import PinholeCamera

DEPTH_STRIDE = 8  # px between the depth samples that mark the cells a frame looked at, its obstacles and floor
FLOOR_Z = 0.05  # m: a depth point lower than this is the floor


@numba.njit(cache=True)
def _fan(grid, density, stamp, mark, x, y, yaw, hfov, rays, step, far, res, ox, oy, unknown_points):
    rows, cols = grid.shape
    total = 0.0
    for i in range(rays):
        a = yaw + hfov * ((i + 0.5) / rays - 0.5)
        ca, sa = math.cos(a), math.sin(a)
        d = step
        while d < far:
            c = int(math.floor((x + d * ca - ox) / res))
            r = int(math.floor((y + d * sa - oy) / res))
            if r < 0 or r >= rows or c < 0 or c >= cols:
                break
            g = grid[r, c]
            if g == UNKNOWN:
                total += unknown_points
                break
            if stamp[r, c] != mark:
                stamp[r, c] = mark
                total += density[r, c]
            if g == OCCUPIED:
                break
            d += step
    return total


class TextureMap:
    """Per-cell feature density from the robot's own frames (see the module docstring)."""

    def __init__(
        self,
        camera: PinholeCamera,
        hfov_rad: float,
        far: float,
        obstacle_band: tuple[float, float] = (0.135, 0.54),
        obstacle_range: float = 4.0,
        size_m: float = 60.0,
    ):
        self.camera, self.hfov, self.far = camera, hfov_rad, far
        self.band, self.obstacle_range, self.size_m = obstacle_band, obstacle_range, size_m
        self.origin: tuple[float, float] | None = None  # set by the first nav map view (its cells align)
        self.resolution = 0.0
        self.points: np.ndarray | None = None
        self.looks: np.ndarray | None = None
        self._view: tuple | None = None  # (navmap view, its density crop, stamp) for predictions

    def _cells(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        r = np.floor((xy[:, 1] - self.origin[1]) / self.resolution).astype(np.int64)
        c = np.floor((xy[:, 0] - self.origin[0]) / self.resolution).astype(np.int64)
        ok = (r >= 0) & (r < self.points.shape[0]) & (c >= 0) & (c < self.points.shape[1])
        return r[ok], c[ok]

    def _init(self, nav: NavMapView) -> None:
        self.resolution = nav.resolution
        n = int(round(self.size_m / nav.resolution))
        pad = n // 2 - np.array(nav.grid.shape[::-1]) // 2  # nav's cells land in the middle
        self.origin = (nav.origin[0] - pad[0] * nav.resolution, nav.origin[1] - pad[1] * nav.resolution)
        self.points = np.zeros((n, n), np.float32)
        self.looks = np.zeros((n, n), np.float32)
        self.obstacles = np.zeros((n, n), bool)
        self.floor = np.zeros((n, n), bool)

    def update(self, nav: NavMapView, depth: np.ndarray, T_map_camera: np.ndarray, landmarks: np.ndarray) -> None:
        """Add one frame: its depth image, its camera pose and its keypoints with depth in the map frame."""
        if self.origin is None:
            self._init(nav)
        cloud = self.camera.depth_cloud(depth, DEPTH_STRIDE)
        cloud = cloud[(cloud[:, 2] > 0) & (cloud[:, 2] < self.far)]
        world = transform(T_map_camera, cloud) if len(cloud) else np.zeros((0, 3))
        near = cloud[:, 2] < self.obstacle_range
        z = world[:, 2]
        r, c = self._cells(world[near & (z >= self.band[0]) & (z <= self.band[1])][:, :2])
        self.obstacles[r, c] = True
        r, c = self._cells(world[near & (z < FLOOR_Z)][:, :2])
        self.floor[r, c] = True
        marks = np.asarray(landmarks, float).reshape(-1, 3)[:, :2]
        lr, lc = self._cells(marks)
        sr, sc = self._cells(world[:, :2])
        cols = self.points.shape[1]  # each cell looked at counts once per frame
        looked = np.unique(np.concatenate([sr * cols + sc, lr * cols + lc]))
        self.looks.flat[looked] += 1.0
        np.add.at(self.points, (lr, lc), 1.0)
        self._view = None

    @staticmethod
    def _density(points: np.ndarray, looks: np.ndarray) -> np.ndarray:
        """Features per frame on every cell (0 where never looked at)."""
        return np.where(looks > 0, points / np.maximum(looks, 1.0), 0.0).astype(np.float32)

    def _crop(self, layer: np.ndarray, nav: NavMapView) -> np.ndarray:
        """``layer`` on ``nav``'s cells (zero outside what the texture map covers)."""
        res = self.resolution
        c0 = int(round((nav.origin[0] - self.origin[0]) / res))
        r0 = int(round((nav.origin[1] - self.origin[1]) / res))
        rows, cols = nav.grid.shape
        out = np.zeros((rows, cols), layer.dtype)
        R0, C0 = max(r0, 0), max(c0, 0)
        R1, C1 = min(r0 + rows, layer.shape[0]), min(c0 + cols, layer.shape[1])
        if R1 > R0 and C1 > C0:
            out[R0 - r0 : R1 - r0, C0 - c0 : C1 - c0] = layer[R0:R1, C0:C1]
        return out

    def for_view(self, nav: NavMapView) -> np.ndarray:
        """The density on ``nav``'s cells (0 outside what the texture map covers)."""
        return self._density(self._crop(self.points, nav), self._crop(self.looks, nav))  # the crop only

    def merged(self, nav: NavMapView) -> NavMapView:
        """The nav map with this map's obstacles (occupied) and seen floor (free where the nav map has nothing)."""
        if self.origin is None:
            return nav
        grid = nav.grid.copy()
        grid[(grid == UNKNOWN) & self._crop(self.floor, nav)] = FREE
        grid[self._crop(self.obstacles, nav)] = OCCUPIED
        return NavMapView(grid, nav.origin, nav.resolution)

    def predict(
        self,
        nav: NavMapView,
        camera_xy: tuple[float, float],
        yaw: float,
        rays: int = 64,
        unknown_points: float = 0.0,
    ) -> float:
        """Features a view from ``camera_xy`` looking along ``yaw`` would find (see the module docstring)."""
        if self._view is None or self._view[0] is not nav:
            grid = np.ascontiguousarray(nav.grid)
            self._view = (nav, grid, self.for_view(nav), np.zeros(nav.grid.shape, np.int64), [0])
        _, grid, dens, stamp, mark = self._view
        mark[0] += 1
        res = nav.resolution
        return float(
            _fan(
                grid, dens, stamp, mark[0], float(camera_xy[0]), float(camera_xy[1]), float(yaw), self.hfov,
                rays, res / 2, self.far, res, float(nav.origin[0]), float(nav.origin[1]), float(unknown_points),
            )
        )  # fmt: skip
