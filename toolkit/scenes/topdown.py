"""Top-down pictures of a scene: the ground-truth grid with plain vs textured obstacles, paths, poses."""

from __future__ import annotations

import math

import cv2
import numpy as np

from toolkit.scenes.occupancy import OccupancyGrid, box_footprint_distance
from toolkit.scenes.spec import SceneSpec

FREE = (245, 245, 245)
OUTSIDE = (200, 200, 200)
TEXTURED = (60, 60, 60)
PLAIN = (235, 190, 120)  # a featureless obstacle: light blue in BGR


class TopDown:
    """Draws on an upscaled copy of the grid; world points map to pixels with y up."""

    def __init__(self, spec: SceneSpec, grid: OccupancyGrid, robot_height: float, scale: int = 4):
        self.grid, self.scale = grid, scale
        rows, cols = grid.shape
        img = np.empty((rows, cols, 3), np.uint8)
        img[:] = FREE
        img[grid.clearance <= 0] = OUTSIDE
        xs, ys = grid.cell_centers()
        for box in spec.obstacles(robot_height):
            inside = box_footprint_distance(box, xs, ys) <= 0
            img[inside] = PLAIN if spec.material(box.material).featureless else TEXTURED
        self.image = cv2.resize(img[::-1], (cols * scale, rows * scale), interpolation=cv2.INTER_NEAREST)

    def px(self, x: float, y: float) -> tuple[int, int]:
        g = self.grid
        u = (x - g.origin[0]) / g.resolution * self.scale
        v = (g.shape[0] - (y - g.origin[1]) / g.resolution) * self.scale
        return int(round(u)), int(round(v))

    def polyline(self, xy: np.ndarray, color: tuple[int, int, int], thickness: int = 2) -> TopDown:
        if len(xy) > 1:
            pts = np.array([self.px(x, y) for x, y in xy], np.int32)
            cv2.polylines(self.image, [pts], False, color, thickness, cv2.LINE_AA)
        return self

    def pose(self, x: float, y: float, yaw: float, color: tuple[int, int, int], radius_m: float = 0.18) -> TopDown:
        c = self.px(x, y)
        r = max(2, int(radius_m / self.grid.resolution * self.scale))
        cv2.circle(self.image, c, r, color, 2, cv2.LINE_AA)
        tip = self.px(x + 2 * radius_m * math.cos(yaw), y + 2 * radius_m * math.sin(yaw))
        cv2.line(self.image, c, tip, color, 2, cv2.LINE_AA)
        return self

    def marker(self, x: float, y: float, color: tuple[int, int, int], radius_m: float = 0.2) -> TopDown:
        cv2.circle(
            self.image, self.px(x, y), max(3, int(radius_m / self.grid.resolution * self.scale)), color, -1, cv2.LINE_AA
        )
        return self

    def label(self, text: str) -> TopDown:
        cv2.putText(self.image, text, (8, 22), cv2.FONT_HERSHEY_SIMPLEX, 0.6, (0, 0, 0), 2, cv2.LINE_AA)
        return self
