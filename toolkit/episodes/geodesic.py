"""Shortest paths on an occupancy grid: 8-connected Dijkstra, then string-pulling for true lengths.

The 8-connected (octile) distance overestimates the Euclidean length of a straight run by up to 8 %,
enough to corrupt a geodesic/Euclidean ratio test. :func:`shortest_path` therefore pulls the Dijkstra
path tight with line-of-sight shortcuts on the navigable cells; its length is what
``info.geodesic_distance`` and SPL use.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

_NEIGHBOURS = [(-1, -1), (-1, 0), (-1, 1), (0, -1), (0, 1), (1, -1), (1, 0), (1, 1)]


@dataclass
class GridGraph:
    """The navigable cells of a boolean mask as a sparse 8-connected graph (edge weights in cells)."""

    mask: np.ndarray
    graph: csr_matrix

    @classmethod
    def from_mask(
        cls, mask: np.ndarray, edge_factor: Callable[[int, int, np.ndarray], np.ndarray] | None = None
    ) -> GridGraph:
        """The graph of ``mask``; ``edge_factor(dr, dc, dst)``, when given, multiplies the length of each edge
        that steps by (dr, dc) into the flat cell indices ``dst`` (a direction-dependent cost: a directed graph)."""
        rows, cols = mask.shape
        idx = np.arange(rows * cols).reshape(rows, cols)
        src, dst, w = [], [], []
        for dr, dc in _NEIGHBOURS:
            a = mask[max(0, -dr) : rows - max(0, dr), max(0, -dc) : cols - max(0, dc)]
            b = mask[max(0, dr) : rows - max(0, -dr) or None, max(0, dc) : cols - max(0, -dc) or None]
            ok = a & b
            if dr and dc:  # no corner cutting past an obstacle
                ok &= mask[max(0, -dr) : rows - max(0, dr), max(0, dc) : cols - max(0, -dc) or None]
                ok &= mask[max(0, dr) : rows - max(0, -dr) or None, max(0, -dc) : cols - max(0, dc)]
            ia = idx[max(0, -dr) : rows - max(0, dr), max(0, -dc) : cols - max(0, dc)][ok]
            ib = ia + dr * cols + dc
            src.append(ia)
            dst.append(ib)
            length = np.full(ia.shape, math.sqrt(2.0) if dr and dc else 1.0)
            w.append(length if edge_factor is None else length * edge_factor(dr, dc, ib))
        n = rows * cols
        graph = csr_matrix((np.concatenate(w), (np.concatenate(src), np.concatenate(dst))), shape=(n, n))
        return cls(mask, graph)

    def distances_from(self, cell: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
        """Octile distance (cells) from ``cell`` to every cell (inf where unreachable), and predecessors."""
        rows, cols = self.mask.shape
        dist, pred = dijkstra(self.graph, indices=cell[0] * cols + cell[1], return_predecessors=True)
        return dist.reshape(rows, cols), pred

    def costs_to(self, cell: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
        """Cost (cells) from every cell to ``cell`` over the directed edges, and each cell's next hop
        towards it (flat index; -9999 where unreachable)."""
        rows, cols = self.mask.shape
        dist, nxt = dijkstra(self.graph.T.tocsr(), indices=cell[0] * cols + cell[1], return_predecessors=True)
        return dist.reshape(rows, cols), nxt


def line_of_sight(mask: np.ndarray, a: tuple[float, float], b: tuple[float, float]) -> bool:
    """Whether the straight segment between cell coordinates ``a`` and ``b`` stays on ``mask``."""
    n = int(math.ceil(2 * max(abs(b[0] - a[0]), abs(b[1] - a[1])))) + 1
    t = np.linspace(0.0, 1.0, n + 1)
    r = np.rint(a[0] + (b[0] - a[0]) * t).astype(int)
    c = np.rint(a[1] + (b[1] - a[1]) * t).astype(int)
    return bool(mask[r, c].all())


def extract_cells(pred: np.ndarray, shape: tuple[int, int], goal: tuple[int, int]) -> list[tuple[int, int]]:
    """Cells from the Dijkstra source to ``goal`` (inclusive) following predecessors."""
    cols = shape[1]
    node = goal[0] * cols + goal[1]
    cells = []
    while node >= 0:
        cells.append((node // cols, node % cols))
        node = pred[node]
    return cells[::-1]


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
