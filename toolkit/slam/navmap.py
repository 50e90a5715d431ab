"""The navigation map: an OctoMap octree of keyframe depth, projected to a 2D free/occupied/unknown grid.

Keyframe depth (every ``pixel_stride``-th pixel, eq. 1) is placed in the map frame at the keyframe's
pose (eq. 2) and inserted into a ``pyoctomap`` OcTree with ray casting (``max_range`` m), so rays mark
free space and endpoints occupied space. The 2D map keeps, per 5 cm cell, only what lies in the
height band ``band`` x camera height above the floor (paper: [0.3, 1.2] x the camera height), which
ignores the floor and anything overhead (a table top, the ceiling):

* occupied (100): an occupied voxel in the band;
* free (0): a free voxel in the band, or the floor seen (an occupied voxel below the band), and no
  occupied voxel in the band;
* unknown (-1): never observed.

Points above the band's top are not inserted (they would cost ray casting that the 2D map never
uses). After a loop closure the octree is rebuilt from all keyframes at their corrected poses when a
keyframe moved by more than half a cell (at ``max_range``) since it was inserted.
The map frame is the SLAM world frame; with ``T_world_camera0`` at the camera's mounting pose, z is up
and 0 is the floor.
"""

from __future__ import annotations

import io
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import pyoctomap
import yaml

from toolkit.io import atomic_write_bytes, atomic_write_text
from toolkit.se3 import inv, rotation_angle, transform
from toolkit.slam.config import NavMapConfig

UNKNOWN, FREE, OCCUPIED = -1, 0, 100


@dataclass
class DepthFrame:
    """A posed depth cloud to insert (what :meth:`NavMap.insert` reads of a keyframe)."""

    T_wc: np.ndarray
    depth_cloud: np.ndarray


class NavMap:
    def __init__(self, cfg: NavMapConfig, T_world_camera0: np.ndarray):
        self.cfg = cfg
        self.tree = pyoctomap.OcTree(cfg.resolution)
        self.band = (cfg.band[0] * cfg.camera_height, cfg.band[1] * cfg.camera_height)
        self.floor_z = float(T_world_camera0[2, 3]) - cfg.camera_height  # map z of the floor
        n = int(round(cfg.size_m / cfg.resolution))
        c = T_world_camera0[:2, 3]
        self.origin = (float(c[0] - cfg.size_m / 2), float(c[1] - cfg.size_m / 2))
        self._grid = np.full((n, n), UNKNOWN, np.int8)
        self._dirty: tuple[np.ndarray, np.ndarray] | None = None  # xy box inserted into since the last projection
        self._inserted_at: dict[int, np.ndarray] = {}  # keyframe id -> the pose its rays were cast from

    @property
    def grid(self) -> np.ndarray:
        """The 2D map (rows = y). Projected from the octree when read: the cells of every box inserted into since
        the last read are recomputed once, which gives the grid a projection after each insert would (a cell's
        value depends on the octree alone), at one pass over the leaves where a read follows many inserts (a
        nav map in a worker process, read at the end)."""
        if self._dirty is not None:
            lo, hi = self._dirty
            self._dirty = None
            self._project(lo, hi)
        return self._grid

    def insert(self, kf) -> tuple[np.ndarray, np.ndarray] | None:
        """Ray-cast one keyframe's depth cloud into the octree (its 2D cells are projected at the next read of
        :attr:`grid`); returns the touched xy box."""
        pts = transform(kf.T_wc, kf.depth_cloud.astype(np.float64))
        top = self.floor_z + self.band[1] + self.cfg.resolution
        pts = pts[pts[:, 2] <= top]
        if hasattr(kf, "id"):
            self._inserted_at[kf.id] = kf.T_wc.copy()
        if len(pts) == 0:
            return None
        origin = kf.T_wc[:3, 3].astype(np.float64)
        self.tree.insertPointCloud(np.ascontiguousarray(pts), origin, max_range=self.cfg.max_range, discretize=True)
        lo = np.minimum(pts[:, :2].min(0), origin[:2]) - self.cfg.resolution
        hi = np.maximum(pts[:, :2].max(0), origin[:2]) + self.cfg.resolution
        if self._dirty is not None:
            lo, hi = np.minimum(self._dirty[0], lo), np.maximum(self._dirty[1], hi)
        self._dirty = (lo, hi)
        return lo, hi

    def rebuild(self, keyframes, force: bool = False) -> bool:
        """After a loop closure: re-insert every keyframe at its corrected pose, unless none moved (since it
        was inserted) by more than half a cell at ``max_range`` (the octree cannot take back one keyframe's
        rays, so it is all or nothing; ``force``: the caller has checked). The 2D grid is projected once at
        the end. Returns whether it rebuilt."""
        keyframes = list(keyframes)
        if not force and not moved_since_insert(self._inserted_at, keyframes, self.cfg):
            return False
        self.tree = pyoctomap.OcTree(self.cfg.resolution)
        self._grid[:] = UNKNOWN
        self._inserted_at = {}
        self._dirty = None
        for kf in keyframes:
            self.insert(kf)
        return True

    def _cells(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        r = np.floor((y - self.origin[1]) / self.cfg.resolution).astype(int)
        c = np.floor((x - self.origin[0]) / self.cfg.resolution).astype(int)
        return r, c

    def _project(self, lo: np.ndarray, hi: np.ndarray) -> None:
        """Recompute the 2D cells inside the xy box [lo, hi] from the octree leaves there."""
        z0, z1 = self.floor_z + self.band[0], self.floor_z + self.band[1]
        bmin = np.array([lo[0], lo[1], self.floor_z - 0.2])
        bmax = np.array([hi[0], hi[1], z1])
        xs, ys, zs, sizes, occ = [], [], [], [], []
        tree = self.tree
        for leaf in tree.begin_leafs_bbx(bmin, bmax):
            c = leaf.getCoordinate()
            node = tree.search(c)  # the bbx iterator does not expose its node
            if node is None:
                continue
            xs.append(c[0])
            ys.append(c[1])
            zs.append(c[2])
            sizes.append(leaf.getSize())
            occ.append(tree.isNodeOccupied(node))
        r0, c0 = self._cells(np.array([lo[0]]), np.array([lo[1]]))
        r1, c1 = self._cells(np.array([hi[0]]), np.array([hi[1]]))
        n = self._grid.shape[0]
        r0, c0, r1, c1 = max(r0[0], 0), max(c0[0], 0), min(r1[0] + 1, n), min(c1[0] + 1, n)
        if not xs or r0 >= r1 or c0 >= c1:
            return
        x, y, z, s, o = map(np.asarray, (xs, ys, zs, sizes, occ))
        in_band = (z + s / 2 > z0) & (z - s / 2 < z1)
        floor = o & (z + s / 2 <= z0)
        occupied = np.zeros((r1 - r0, c1 - c0), bool)
        free = np.zeros_like(occupied)
        res = self.cfg.resolution
        for mask, target in ((o & in_band, occupied), ((~o & in_band) | floor, free)):
            if not mask.any():
                continue
            # a pruned leaf covers size/res cells per side: rasterise its footprint
            for k in np.unique(np.rint(s[mask] / res).astype(int)):
                sel = mask & (np.rint(s / res).astype(int) == k)
                offs = (np.arange(k) - (k - 1) / 2) * res
                gx = np.broadcast_to(x[sel][:, None, None] + offs[None, :, None], (sel.sum(), k, k)).ravel()
                gy = np.broadcast_to(y[sel][:, None, None] + offs[None, None, :], (sel.sum(), k, k)).ravel()
                rr, cc = self._cells(gx, gy)
                rr, cc = rr - r0, cc - c0
                ok = (rr >= 0) & (rr < target.shape[0]) & (cc >= 0) & (cc < target.shape[1])
                target[rr[ok], cc[ok]] = True
        block = np.full(occupied.shape, UNKNOWN, np.int8)
        block[free] = FREE
        block[occupied] = OCCUPIED
        self._grid[r0:r1, c0:c1] = block

    # ---- files -------------------------------------------------------------------------------------------
    def save(self, stem: str | Path) -> None:
        """``stem.npy`` (int8: -1 unknown, 0 free, 100 occupied; rows = y), ``stem.png``, ``stem.yaml``
        (ROS map_server), and the octree as ``stem.bt``."""
        stem = Path(stem)
        buf = io.BytesIO()
        np.save(buf, self.grid)
        atomic_write_bytes(stem.with_suffix(".npy"), buf.getvalue())
        img = np.full(self.grid.shape, 205, np.uint8)
        img[self.grid == FREE] = 254
        img[self.grid == OCCUPIED] = 0
        ok, png = cv2.imencode(".png", img[::-1])
        atomic_write_bytes(stem.with_suffix(".png"), png.tobytes())
        meta = {
            "image": stem.with_suffix(".png").name,
            "resolution": self.cfg.resolution,
            "origin": [self.origin[0], self.origin[1], 0.0],
            "negate": 0,
            "occupied_thresh": 0.65,
            "free_thresh": 0.196,
            "band_m": [float(self.band[0]), float(self.band[1])],
            "values": {"unknown": UNKNOWN, "free": FREE, "occupied": OCCUPIED},
        }
        atomic_write_text(stem.with_suffix(".yaml"), yaml.safe_dump(meta, sort_keys=True))
        self.tree.writeBinary(str(stem.with_suffix(".bt")))


def moved_since_insert(inserted_at: dict[int, np.ndarray], keyframes, cfg: NavMapConfig) -> bool:
    """Whether any keyframe moved, since its rays were cast, by more than half a cell at ``max_range``."""
    half_cell = cfg.resolution / 2
    for kf in keyframes:
        T0 = inserted_at.get(kf.id)
        if T0 is None:  # not inserted yet (the keyframe that closed the loop)
            continue
        d = inv(T0) @ kf.T_wc
        if np.linalg.norm(d[:3, 3]) + cfg.max_range * rotation_angle(d[:3, :3]) > half_cell:
            return True
    return False
