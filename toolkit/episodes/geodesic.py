"""Shortest paths on an occupancy grid: 8-connected Dijkstra, then string-pulling for true lengths.

The 8-connected (octile) distance overestimates the Euclidean length of a straight run by up to 8 %,
enough to corrupt a geodesic/Euclidean ratio test. :func:`shortest_path` therefore pulls the Dijkstra
path tight with line-of-sight shortcuts on the navigable cells; its length is what
``info.geodesic_distance`` and SPL use.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from toolkit.episodes.grid_search import follow, search


@dataclass
class GridGraph:
    """The navigable cells of a boolean mask as an 8-connected graph (step lengths in cells), searched by
    :func:`toolkit.episodes.grid_search.search`; ``factors`` (8, rows, cols), when given, multiplies the
    length of each step ``grid_search.STEPS[k]`` into a cell (a direction-dependent cost)."""

    mask: np.ndarray
    factors: np.ndarray | None = None

    @classmethod
    def from_mask(cls, mask: np.ndarray, factors: np.ndarray | None = None) -> GridGraph:
        """The graph of ``mask`` (True = navigable), with optional per-direction step factors."""
        mask = np.asarray(mask, bool)
        return cls(mask, None if factors is None else np.asarray(factors, np.float64))

    @property
    def cost(self) -> np.ndarray:
        return np.where(self.mask, 1.0, np.inf)

    def distances_from(self, cell: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
        """Octile distance (cells) from ``cell`` to every cell (inf where unreachable), and predecessors
        (flat indices, -1 for none)."""
        return search(self.cost, cell, factors=self.factors)

    def costs_to(self, cell: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
        """Cost (cells) from every cell to ``cell``, and each cell's next hop towards it (flat index; -1
        where none)."""
        return search(self.cost, cell, factors=self.factors, reverse=True)


def line_of_sight(mask: np.ndarray, a: tuple[float, float], b: tuple[float, float]) -> bool:
    """Whether the straight segment between cell coordinates ``a`` and ``b`` stays on ``mask``."""
    n = int(math.ceil(2 * max(abs(b[0] - a[0]), abs(b[1] - a[1])))) + 1
    t = np.linspace(0.0, 1.0, n + 1)
    r = np.rint(a[0] + (b[0] - a[0]) * t).astype(int)
    c = np.rint(a[1] + (b[1] - a[1]) * t).astype(int)
    return bool(mask[r, c].all())


def extract_cells(pred: np.ndarray, shape: tuple[int, int], goal: tuple[int, int]) -> list[tuple[int, int]]:
    """Cells from the search's source to ``goal`` (inclusive) following predecessors."""
    return follow(pred, shape, goal)[::-1]


def string_pull(mask: np.ndarray, cells: list[tuple[int, int]]) -> list[tuple[int, int]]:
    """Greedy line-of-sight shortcutting: keep only the turning cells of a grid path."""
    if len(cells) <= 2:
        return list(cells)
    out = [cells[0]]
    anchor = 0
    while anchor < len(cells) - 1:
        nxt = anchor + 1
        while nxt + 1 < len(cells) and line_of_sight(mask, cells[anchor], cells[nxt + 1]):
            nxt += 1
        out.append(cells[nxt])
        anchor = nxt
    return out


def polyline_length(points: np.ndarray) -> float:
    return float(np.linalg.norm(np.diff(np.asarray(points, float), axis=0), axis=1).sum()) if len(points) > 1 else 0.0


def shortest_path(
    graph: GridGraph, start: tuple[int, int], goal: tuple[int, int], pred: np.ndarray | None = None
) -> list[tuple[int, int]] | None:
    """Taut shortest path (turning cells, start and goal included) or None if unreachable."""
    if pred is None:
        _, pred = graph.distances_from(start)
    cells = extract_cells(pred, graph.mask.shape, goal)
    if cells[0] != tuple(start):
        return None
    return string_pull(graph.mask, cells)
