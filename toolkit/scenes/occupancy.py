"""Ground-truth 2D occupancy of a scene: exact clearance to obstacle footprints on a regular grid.

The grid stores, for each cell centre, the distance (m) to the nearest obstacle footprint (0 inside an
obstacle and outside the apartment). A robot of radius ``r`` may stand on a cell iff ``clearance > r``,
which makes the grid robot-footprint aware for any radius without re-rasterising.

Files (ROS ``map_server`` style): ``<stem>.npy`` (float32 clearance, row = y, column = x),
``<stem>.yaml`` (resolution, origin of the lower-left cell corner, thresholds) and ``<stem>.png``
(occupied black, free white, outside grey; top row = largest y, as map_server expects).
"""

from __future__ import annotations

import io
import math
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import yaml

from toolkit.errors import DataError
from toolkit.io import atomic_write_bytes, atomic_write_text
from toolkit.scenes.spec import Box, Role, SceneSpec


def box_footprint_distance(box: Box, xs: np.ndarray, ys: np.ndarray) -> np.ndarray:
    """Distance from points (``xs``, ``ys`` broadcastable arrays) to the box's 2D footprint (0 inside)."""
    c, s = math.cos(box.yaw), math.sin(box.yaw)
    dx, dy = xs - box.center[0], ys - box.center[1]
    u, v = c * dx + s * dy, -s * dx + c * dy  # point in the box frame
    qx = np.maximum(np.abs(u) - box.half_size[0], 0.0)
    qy = np.maximum(np.abs(v) - box.half_size[1], 0.0)
    return np.hypot(qx, qy)


def box_footprint_aabb(box: Box) -> tuple[float, float, float, float]:
    """Axis-aligned bounds (x0, y0, x1, y1) of a box's rotated footprint."""
    c, s = abs(math.cos(box.yaw)), abs(math.sin(box.yaw))
    ex = c * box.half_size[0] + s * box.half_size[1]
    ey = s * box.half_size[0] + c * box.half_size[1]
    return box.center[0] - ex, box.center[1] - ey, box.center[0] + ex, box.center[1] + ey


@dataclass
class OccupancyGrid:
    """Clearance field on a grid; ``origin`` is the world (x, y) of the lower-left corner of cell (0, 0)."""

    clearance: np.ndarray
    resolution: float
    origin: tuple[float, float]

    @property
    def shape(self) -> tuple[int, int]:
        return self.clearance.shape  # (rows = y, cols = x)

    @property
    def occupied(self) -> np.ndarray:
        return self.clearance <= 0.0

    def navigable(self, radius: float) -> np.ndarray:
        """Cells where a disc robot of ``radius`` metres fits."""
        return self.clearance > radius

    def cell_centers(self) -> tuple[np.ndarray, np.ndarray]:
        rows, cols = self.shape
        xs = self.origin[0] + (np.arange(cols) + 0.5) * self.resolution
        ys = self.origin[1] + (np.arange(rows) + 0.5) * self.resolution
        return xs[None, :], ys[:, None]

    def world_to_cell(self, x: float, y: float) -> tuple[int, int]:
        """(row, col) of the cell containing the world point; may be outside the grid."""
        return (
            int(math.floor((y - self.origin[1]) / self.resolution)),
            int(math.floor((x - self.origin[0]) / self.resolution)),
        )

    def cell_to_world(self, row: int | np.ndarray, col: int | np.ndarray) -> tuple:
        return (
            self.origin[0] + (np.asarray(col) + 0.5) * self.resolution,
            self.origin[1] + (np.asarray(row) + 0.5) * self.resolution,
        )

    def in_bounds(self, row: int, col: int) -> bool:
        return 0 <= row < self.shape[0] and 0 <= col < self.shape[1]

    def clearance_at(self, x: float, y: float) -> float:
        r, c = self.world_to_cell(x, y)
        return float(self.clearance[r, c]) if self.in_bounds(r, c) else 0.0

    # ---- files -----------------------------------------------------------------------------------
    def save(self, stem: str | Path) -> None:
        """Write ``stem.npy``, ``stem.yaml`` and ``stem.png`` atomically."""
        stem = Path(stem)
        buf = io.BytesIO()
        np.save(buf, self.clearance.astype(np.float32))
        atomic_write_bytes(stem.with_suffix(".npy"), buf.getvalue())
        meta = {
            "image": stem.with_suffix(".png").name,
            "clearance": stem.with_suffix(".npy").name,
            "resolution": float(self.resolution),
            "origin": [float(self.origin[0]), float(self.origin[1]), 0.0],
            "negate": 0,
            "occupied_thresh": 0.65,
            "free_thresh": 0.196,
            "frame": "world, z up; rows = y, cols = x in the .npy; PNG top row = largest y",
        }
        atomic_write_text(stem.with_suffix(".yaml"), yaml.safe_dump(meta, sort_keys=True))
        ok, png = cv2.imencode(".png", self.to_image())
        atomic_write_bytes(stem.with_suffix(".png"), png.tobytes())

    def to_image(self) -> np.ndarray:
        """map_server-style greyscale image: free 254, occupied 0 (flipped so the top row is max y)."""
        img = np.where(self.occupied, 0, 254).astype(np.uint8)
        return np.ascontiguousarray(img[::-1])

    @classmethod
    def load(cls, stem: str | Path) -> OccupancyGrid:
        stem = Path(stem)
        meta_path, npy_path = stem.with_suffix(".yaml"), stem.with_suffix(".npy")
        if not meta_path.is_file() or not npy_path.is_file():
            raise DataError(f"ground-truth map {stem}.yaml/.npy missing; regenerate with `safenav generate`")
        meta = yaml.safe_load(meta_path.read_text())
        try:
            clearance = np.load(npy_path)
        except ValueError as exc:
            raise DataError(f"{npy_path}: corrupt map ({exc}); regenerate with `safenav generate`") from exc
        return cls(clearance.astype(np.float32), float(meta["resolution"]), tuple(meta["origin"][:2]))


def compute_occupancy(
    spec: SceneSpec, robot_height: float, resolution: float = 0.05, margin: float = 0.25
) -> OccupancyGrid:
    """Exact clearance grid of ``spec`` for obstacles a robot ``robot_height`` tall can touch."""
    x0, y0, x1, y1 = spec.bounds
    ox, oy = x0 - margin, y0 - margin
    cols = int(math.ceil((x1 - x0 + 2 * margin) / resolution))
    rows = int(math.ceil((y1 - y0 + 2 * margin) / resolution))
    grid = OccupancyGrid(np.full((rows, cols), np.inf, np.float32), resolution, (ox, oy))
    xs, ys = grid.cell_centers()
    for box in spec.obstacles(robot_height):
        np.minimum(grid.clearance, box_footprint_distance(box, xs, ys), out=grid.clearance)
    inside = np.zeros((rows, cols), bool)
    for box in spec.boxes:
        if box.role == Role.FLOOR:
            inside |= box_footprint_distance(box, xs, ys) <= 0.0
    grid.clearance[~inside] = 0.0
    grid.clearance[~np.isfinite(grid.clearance)] = 0.0
    return grid
