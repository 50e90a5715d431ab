"""A* on an occupancy grid: 8-connected, octile heuristic, compiled with numba.

``astar(cost, start, goal)`` finds the cheapest 8-connected path where entering a cell costs its
``cost`` (>= 1; ``inf`` = blocked) times the step length (1 or sqrt 2), with no corner cutting past a
blocked cell. The octile distance is admissible for that metric, so the path is optimal.
``plan_on_map`` builds the costs from a navigation map: occupied cells inflated by the robot radius
plus a margin are blocked; unknown cells cost ``unknown_cost`` (optimistic: the space is unexplored).
"""

from __future__ import annotations

import heapq
import math
from dataclasses import dataclass

import numba
import numpy as np
from scipy import ndimage

SQRT2 = math.sqrt(2.0)
UNKNOWN, FREE, OCCUPIED = -1, 0, 100


@numba.njit(cache=True)
def _astar(cost: np.ndarray, sr: int, sc: int, gr: int, gc: int):
    rows, cols = cost.shape
    g = np.full((rows, cols), np.inf)
    parent = np.full((rows, cols), -1, np.int64)
    closed = np.zeros((rows, cols), np.bool_)
    g[sr, sc] = 0.0
    heap = [(0.0, 0.0, sr * cols + sc)]  # (f, -g, node): among equal f, expand the deepest first
    drs = np.array([-1, -1, -1, 0, 0, 1, 1, 1])
    dcs = np.array([-1, 0, 1, -1, 1, -1, 0, 1])
    while heap:
        _, _, node = heapq.heappop(heap)
        r, c = node // cols, node % cols
        if closed[r, c]:
            continue
        closed[r, c] = True
        if r == gr and c == gc:
            break
        for k in range(8):
            nr, nc = r + drs[k], c + dcs[k]
            if nr < 0 or nr >= rows or nc < 0 or nc >= cols or closed[nr, nc] or not np.isfinite(cost[nr, nc]):
                continue
            diagonal = drs[k] != 0 and dcs[k] != 0
            if diagonal and (not np.isfinite(cost[r, nc]) or not np.isfinite(cost[nr, c])):
                continue  # no corner cutting
            step = SQRT2 if diagonal else 1.0
            ng = g[r, c] + step * cost[nr, nc]
            if ng < g[nr, nc]:
                g[nr, nc] = ng
                parent[nr, nc] = node
                dr, dc = abs(nr - gr), abs(nc - gc)
                h = (dr + dc) + (SQRT2 - 2.0) * min(dr, dc)  # octile distance
                heapq.heappush(heap, (ng + h, -ng, nr * cols + nc))
    return g[gr, gc], parent


def astar(
    cost: np.ndarray, start: tuple[int, int], goal: tuple[int, int]
) -> tuple[float, list[tuple[int, int]] | None]:
    """(path cost in cells, cells from start to goal) or (inf, None) when there is no path."""
    cost = np.ascontiguousarray(cost, np.float64)
    if not (np.isfinite(cost[start]) and np.isfinite(cost[goal])):
        return math.inf, None
    total, parent = _astar(cost, int(start[0]), int(start[1]), int(goal[0]), int(goal[1]))
    if not np.isfinite(total):
        return math.inf, None
    cols = cost.shape[1]
    path, node = [], goal[0] * cols + goal[1]
    while node >= 0:
        path.append((node // cols, node % cols))
        node = parent[node // cols, node % cols]
    return float(total), path[::-1]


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
) -> np.ndarray:
    """Cell costs: inf within ``inflation_m`` of an occupied cell, ``unknown_cost`` on unknown cells, else 1.
    Pass ``clearance`` (:func:`clearance_map`) when it is already computed."""
    if clearance is None:
        clearance = clearance_map(grid, resolution)
    cost = np.where(grid == UNKNOWN, unknown_cost, 1.0)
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
) -> PlanResult:
    """A* between world points on a navigation map (rows = y, cols = x; ``origin`` = lower-left corner)."""
    cost = costs_from_map(grid, resolution, inflation_m, unknown_cost, clearance)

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
