"""What the robot could know: its seen map as the mode experts' world (``flat.expert_knowledge: seen``).

The flat experts search over the scene's ground-truth obstacles by default, so they turn away from a wall
before the camera has seen it; a clone, whose inputs hold only what the scan shows and the seen map
remembers, cannot learn such labels (docs/policies.md, session 19). Here the experts' obstacles are the
seen map's occupied cells around the robot (each a square footprint, so the experts' exact disc-vs-box
kinematics run unchanged) and their paths run on a clearance grid of those cells, unknown cells counting
as free -- as A* on the robot's own map plans through them.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.ndimage import distance_transform_edt

from toolkit.experts.field import CostField, FieldConfig
from toolkit.rl.map_rays import OCCUPIED
from toolkit.scenes.occupancy import OccupancyGrid
from toolkit.sim.kinematics import CollisionWorld

KNOWN_WINDOW_M = 2.0  # half-side of the seen-map window the experts' paths run on
CONTACT_M = 1.6  # obstacle cells kept for the experts' kinematics: collision avoidance looks 3 steps + 1 m ahead


class SeenKnowledge:
    """The seen map of a :class:`~toolkit.flat.world.FlatWorld`, cut around the robot into the experts' world."""

    def __init__(self, seen: np.ndarray, resolution: float, origin: tuple[float, float], radius: float):
        """``seen``: the world's seen map (read at each call: it grows as the robot drives)."""
        self.seen, self.resolution, self.origin, self.radius = seen, resolution, origin, radius

    def around(self, x: float, y: float, half: float = KNOWN_WINDOW_M) -> tuple[OccupancyGrid, CollisionWorld]:
        """(clearance grid, obstacle footprints) of the seen occupied cells within ``half`` metres of (x, y)."""
        res = self.resolution
        r = int(math.floor((y - self.origin[1]) / res))
        c = int(math.floor((x - self.origin[0]) / res))
        n = int(math.ceil(half / res))
        r0, c0 = max(r - n, 0), max(c - n, 0)
        window = self.seen[r0 : r + n + 1, c0 : c + n + 1]
        origin = (self.origin[0] + c0 * res, self.origin[1] + r0 * res)
        occupied = window == OCCUPIED
        if occupied.any():
            # distance between cell centres, less half a cell: from a cell's centre to the occupied square's edge
            clearance = np.maximum(distance_transform_edt(~occupied) * res - res / 2, 0.0)
        else:
            clearance = np.full(window.shape, np.inf)
        rows, cols = np.nonzero(occupied)
        centres = np.stack([origin[0] + (cols + 0.5) * res, origin[1] + (rows + 0.5) * res], 1)
        centres = centres[np.hypot(centres[:, 0] - x, centres[:, 1] - y) < CONTACT_M]
        return OccupancyGrid(clearance, res, origin), CollisionWorld.from_squares(centres, res / 2)

    def field_to(self, grid: OccupancyGrid, target_xy) -> CostField:
        """The shortest-path field to ``target_xy`` on a known grid (no view weights: nothing is rendered)."""
        return CostField(grid, self.radius, (float(target_xy[0]), float(target_xy[1])), None, FieldConfig(weight=0))
