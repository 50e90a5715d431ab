"""Feature-aware cost-to-go on the ground-truth grid (the Safe expert's A*).

An 8-connected step from cell a into cell b, heading theta, costs ``length x (1 + weight x risk(b, theta))``,
where ``risk`` grows from 0 where the trackability map predicts ``good`` or more ORB features with depth
for that view to 1 at ``bad`` or fewer. With ``weight = 0`` it is the shortest path. One Dijkstra from
the target over the reversed edges gives every cell's cost to go and its next hop towards the target.
"""

from __future__ import annotations

import math

import numpy as np
from pydantic import Field

from toolkit.config import StrictModel
from toolkit.episodes.geodesic import GridGraph
from toolkit.episodes.grid_search import STEPS
from toolkit.scenes.occupancy import OccupancyGrid
from toolkit.scenes.trackability import TrackabilityMap


class FieldConfig(StrictModel):
    """How much the Safe expert's path avoids untrackable views."""

    weight: float = Field(4.0, ge=0, description="extra cost of a fully untrackable step, x its length (0: shortest)")
    good: float = Field(450.0, gt=0, description="ORB features with depth at which a view costs nothing extra")
    bad: float = Field(150.0, ge=0, description="ORB features with depth at which a view costs the full weight")
    margin: float = Field(0.1, ge=0, description="clearance beyond the robot radius the path keeps where it can, m")


def view_risk(counts: np.ndarray | float, cfg: FieldConfig) -> np.ndarray | float:
    """0 (trackable) .. 1 (untrackable) for predicted feature counts."""
    return np.clip((cfg.good - np.asarray(counts, float)) / max(cfg.good - cfg.bad, 1e-6), 0.0, 1.0)


class CostField:
    """Cost to go (metres of weighted path) and next hops to one target cell."""

    def __init__(
        self,
        grid: OccupancyGrid,
        radius: float,
        target_xy: tuple[float, float],
        tmap: TrackabilityMap | None,
        cfg: FieldConfig,
    ):
        self.grid = grid
        self.target = np.asarray(target_xy, float)
        cell = grid.world_to_cell(*target_xy)
        xs, ys = grid.cell_centers()
        xs, ys = np.broadcast_arrays(xs, ys)
        self.layers = []
        for m in (cfg.margin, 0.02):  # fall back to a tight margin where the wide one leaves no path
            mask = grid.navigable(radius + m)
            if grid.in_bounds(*cell):
                mask[cell] = True
            factors = None
            if tmap is not None and cfg.weight > 0:
                factors = np.stack(
                    [
                        1.0 + cfg.weight * view_risk(tmap.at(xs, ys, math.atan2(dr, dc)), cfg)  # rows +y, cols +x
                        for dr, dc in STEPS
                    ]
                )
            graph = GridGraph.from_mask(mask, factors)
            cost, nxt = graph.costs_to(cell) if grid.in_bounds(*cell) else (np.full(mask.shape, np.inf), None)
            self.layers.append((mask, cost * grid.resolution, nxt))

    def _layer(self, x: float, y: float):
        cell = self.grid.world_to_cell(x, y)
        for _mask, cost, nxt in self.layers:
            if self.grid.in_bounds(*cell) and np.isfinite(cost[cell]):
                return cell, cost, nxt
        return cell, None, None

    def cost(self, x: float, y: float) -> float:
        """Cost to go from (x, y), metres (inf where no path)."""
        cell, cost, _ = self._layer(x, y)
        return float(cost[cell]) if cost is not None else math.inf

    def path(self, x: float, y: float, max_cells: int = 4000) -> np.ndarray:
        """World points from (x, y) along the next hops to the target (just the target where no path)."""
        cell, cost, nxt = self._layer(x, y)
        if cost is None:
            return np.array([[x, y], self.target])
        cols = self.grid.shape[1]
        node, pts = cell[0] * cols + cell[1], [(x, y)]
        for _ in range(max_cells):
            node = int(nxt[node])
            if node < 0:
                break
            pts.append(tuple(self.grid.cell_to_world(node // cols, node % cols)))
        pts.append(tuple(self.target))
        return np.array(pts, float)
