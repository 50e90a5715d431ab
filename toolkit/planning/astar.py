"""A* on an occupancy grid: 8-connected, octile heuristic, compiled with numba.

``astar(cost, start, goal)`` finds the cheapest 8-connected path where entering a cell costs its
``cost`` (>= 1; ``inf`` = blocked) times the step length (1 or sqrt 2), with no corner cutting past a
blocked cell. The octile distance is admissible for that metric, so the path is optimal. The search is
the toolkit's one shortest-path search (:mod:`toolkit.episodes.grid_search`), shared with the geodesic
distances, the oracle and the experts.
``plan_on_map`` builds the costs from a navigation map: occupied cells inflated by the robot radius
plus a margin are blocked; unknown cells cost ``unknown_cost`` (optimistic: the space is unexplored); with a
``clearance_cost`` a cell within ``clearance_band`` beyond the inflation costs up to that much more, falling
linearly to nothing at the band's edge (ROS costmap's inflation decay: paths keep to the middle of free space).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from toolkit.episodes.grid_search import follow, search

UNKNOWN, FREE, OCCUPIED = -1, 0, 100


def astar(
    cost: np.ndarray, start: tuple[int, int], goal: tuple[int, int]
) -> tuple[float, list[tuple[int, int]] | None]:
    """(path cost in cells, cells from start to goal) or (inf, None) when there is no path."""
    cost = np.ascontiguousarray(cost, np.float64)
    if not (np.isfinite(cost[start]) and np.isfinite(cost[goal])):
        return math.inf, None
    dist, parent = search(cost, start, goal)
    if not np.isfinite(dist[goal]):
        return math.inf, None
    return float(dist[goal]), follow(parent, cost.shape, goal)[::-1]


@dataclass
class PlanResult:
    """A* result in world coordinates; ``path`` is None when the goal is unreachable."""

    path: np.ndarray | None  # (n, 2) world xy, metres, start first
    cost: float
    blocked_start: bool = False

    @property
    def found(self) -> bool:
        return self.path is not None


def clearance_map(grid: np.ndarray, resolution: float) -> np.ndarray:
    """Distance (m) from every cell to the nearest occupied one (inf when there is none)."""
    occupied = grid == OCCUPIED
    if not occupied.any():
        return np.full(grid.shape, np.inf)
    return ndimage.distance_transform_edt(~occupied) * resolution


def costs_from_map(
    grid: np.ndarray,
    resolution: float,
    inflation_m: float,
    unknown_cost: float = 2.0,
    clearance: np.ndarray | None = None,
    clearance_cost: float = 0.0,
    clearance_band: float = 0.3,
    extra_cost: np.ndarray | None = None,
) -> np.ndarray:
    """Cell costs: inf within ``inflation_m`` of an occupied cell, ``unknown_cost`` on unknown cells, else 1, plus
    up to ``clearance_cost`` near the inflation (decaying to 0 at ``clearance_band`` m beyond it). Pass
    ``clearance`` (:func:`clearance_map`) when it is already computed."""
    if clearance is None:
        clearance = clearance_map(grid, resolution)
    cost = np.where(grid == UNKNOWN, unknown_cost, 1.0)
    if clearance_cost > 0:
        cost = cost + clearance_cost * np.clip(1.0 - (clearance - inflation_m) / clearance_band, 0.0, 1.0)
    if extra_cost is not None:
        cost = cost + extra_cost
    cost[clearance <= inflation_m] = np.inf
    return cost


def plan_on_map(
    grid: np.ndarray,
    origin: tuple[float, float],
    resolution: float,
    start_xy,
    goal_xy,
    inflation_m: float,
    unknown_cost: float = 2.0,
    clearance: np.ndarray | None = None,
    clearance_cost: float = 0.0,
    clearance_band: float = 0.3,
    extra_cost: np.ndarray | None = None,
) -> PlanResult:
    """A* between world points on a navigation map (rows = y, cols = x; ``origin`` = lower-left corner);
    ``extra_cost``: per cell, added to each free or unknown cell's cost."""
    cost = costs_from_map(
        grid, resolution, inflation_m, unknown_cost, clearance, clearance_cost, clearance_band, extra_cost
    )

    def cell(p):
        return (
            int(np.clip((p[1] - origin[1]) // resolution, 0, grid.shape[0] - 1)),
            int(np.clip((p[0] - origin[0]) // resolution, 0, grid.shape[1] - 1)),
        )

    s, g = cell(start_xy), cell(goal_xy)
    blocked = not np.isfinite(cost[s])
    if blocked:  # the robot's own cell looks occupied (map noise next to it): let it start anyway
        cost[s] = 1.0
    if not np.isfinite(cost[g]):
        cost[g] = unknown_cost
    total, cells = astar(cost, s, g)
    if cells is None:
        return PlanResult(None, math.inf, blocked)
    xy = np.array([[origin[0] + (c + 0.5) * resolution, origin[1] + (r + 0.5) * resolution] for r, c in cells])
    xy[0], xy[-1] = start_xy[:2], goal_xy[:2]
    return PlanResult(xy, total * resolution, blocked)
