"""The one shortest-path search of the toolkit: best-first search on an 8-connected cost grid (numba).

Every shortest path is found here: the geodesic distances of the episodes and the success metrics
(:class:`~toolkit.episodes.geodesic.GridGraph`), the A* of the global planner
(:func:`toolkit.planning.astar.astar`), the oracle's distance field and the experts' cost-to-go fields.
One metric for all of them: a step from a cell to one of its 8 neighbours costs the step length (1 or
sqrt 2 cells) times the ``cost`` of the cell it enters (``inf`` = cannot be entered), times an optional
per-direction factor of that cell; a diagonal step may not cut the corner of a blocked cell.

:func:`search` runs Dijkstra over the whole grid, or A* (octile heuristic, admissible when every cost
and factor is >= 1) when a goal is given, from a source or (``reverse``) towards a target over the
reversed edges: the cost to go from every cell, for direction-dependent costs.
"""

from __future__ import annotations

import heapq
import math

import numba
import numpy as np

SQRT2 = math.sqrt(2.0)
# the 8 steps (row, column); the order is fixed: it decides between paths of equal cost
STEPS = ((-1, -1), (-1, 0), (-1, 1), (0, -1), (0, 1), (1, -1), (1, 0), (1, 1))
_DR = np.array([s[0] for s in STEPS], np.int64)
_DC = np.array([s[1] for s in STEPS], np.int64)
NO_FACTORS = np.ones((1, 1, 1))


@numba.njit(cache=True)
def _search(cost, factors, use_factors, drs, dcs, src_r, src_c, goal_r, goal_c, reverse):
    rows, cols = cost.shape
    dist = np.full((rows, cols), np.inf)
    link = np.full(rows * cols, -1, np.int64)  # forward: predecessor; reverse: next hop towards the target
    closed = np.zeros((rows, cols), np.bool_)
    dist[src_r, src_c] = 0.0
    heap = [(0.0, 0.0, src_r * cols + src_c)]  # (f, -g, node): among equal f, expand the deepest first
    while heap:
        _, _, node = heapq.heappop(heap)
        r, c = node // cols, node % cols
        if closed[r, c]:
            continue
        closed[r, c] = True
        if r == goal_r and c == goal_c:
            break
        for k in range(8):
            # forward: the step k leads from (r, c) into (nr, nc); reverse: it leads from (nr, nc) into (r, c)
            if reverse:
                nr, nc = r - drs[k], c - dcs[k]
            else:
                nr, nc = r + drs[k], c + dcs[k]
            if nr < 0 or nr >= rows or nc < 0 or nc >= cols or closed[nr, nc] or not np.isfinite(cost[nr, nc]):
                continue
            diagonal = drs[k] != 0 and dcs[k] != 0
            if diagonal and (not np.isfinite(cost[r, nc]) or not np.isfinite(cost[nr, c])):
                continue  # no corner cutting
            er, ec = (r, c) if reverse else (nr, nc)  # the cell the step enters
            step = (SQRT2 if diagonal else 1.0) * cost[er, ec]
            if use_factors:
                step *= factors[k, er, ec]
            ng = dist[r, c] + step
            if ng < dist[nr, nc]:
                dist[nr, nc] = ng
                link[nr * cols + nc] = node
                h = 0.0
                if goal_r >= 0:
                    dr, dc = abs(nr - goal_r), abs(nc - goal_c)
                    h = (dr + dc) + (SQRT2 - 2.0) * min(dr, dc)  # octile distance
                heapq.heappush(heap, (ng + h, -ng, nr * cols + nc))
    return dist, link


def search(
    cost: np.ndarray,
    source: tuple[int, int],
    goal: tuple[int, int] | None = None,
    factors: np.ndarray | None = None,
    reverse: bool = False,
) -> tuple[np.ndarray, np.ndarray]:
    """(cost field in cells, links) of a search from ``source``: inf where unreached.

    ``factors`` (8, rows, cols), when given, multiplies the cost of entering each cell by step ``STEPS[k]``.
    ``goal``: stop once it is reached (A*; the field is then exact only along the way). ``reverse``: costs to
    reach ``source`` from every cell. Links are flat cell indices (-1: none): each cell's predecessor, or in
    reverse its next hop towards ``source``.
    """
    cost = np.ascontiguousarray(cost, np.float64)
    use = factors is not None
    if use and factors.shape != (8, *cost.shape):
        raise ValueError(f"factors must have shape (8, {cost.shape[0]}, {cost.shape[1]}), not {factors.shape}")
    fac = np.ascontiguousarray(factors, np.float64) if use else NO_FACTORS
    gr, gc = goal if goal is not None else (-1, -1)
    return _search(cost, fac, use, _DR, _DC, int(source[0]), int(source[1]), int(gr), int(gc), reverse)


def follow(link: np.ndarray, shape: tuple[int, int], cell: tuple[int, int]) -> list[tuple[int, int]]:
    """Cells along ``link`` from ``cell`` (inclusive) until a cell without one."""
    cols = shape[1]
    node, cells = cell[0] * cols + cell[1], []
    while node >= 0:
        cells.append((node // cols, node % cols))
        node = link[node]
    return cells
