"""Compiled inner loops of tracking (numba): the search by projection and the Gauss-Newton system of the
motion-only pose refinement.

Both ran as numpy over per-candidate arrays: a KD-tree query returning a Python list per projected point,
and ``einsum`` over (n, 3, 6) Jacobians, about 11 ms a call each and two to four calls a frame
(docs/benchmarks.md). These loops compute the same quantities in one pass without temporaries.
"""

from __future__ import annotations

import numba
import numpy as np
from numba import types
from numba.extending import intrinsic

POPCOUNT = np.array([bin(i).count("1") for i in range(256)], np.uint8)  # set bits of each byte value
NO_SECOND = np.iinfo(np.int32).max


@numba.njit(cache=True, inline="always")
def _hamming(a: np.ndarray, b: np.ndarray) -> int:
    d = 0
    for j in range(a.shape[0]):
        d += POPCOUNT[a[j] ^ b[j]]
    return d


@numba.njit(cache=True)
def _grid_order(kp_uv: np.ndarray, cell: float, cols: int, rows: int) -> tuple[np.ndarray, np.ndarray]:
    """Keypoints bucketed by ``cell``-pixel squares: (keypoint order, start offset of each bucket)."""
    n = kp_uv.shape[0]
    bucket = np.empty(n, np.int64)
    for k in range(n):
        c = min(max(int(kp_uv[k, 0] // cell), 0), cols - 1)
        r = min(max(int(kp_uv[k, 1] // cell), 0), rows - 1)
        bucket[k] = r * cols + c
    order = np.argsort(bucket, kind="mergesort")  # stable: within a bucket, ascending keypoint index
    start = np.zeros(rows * cols + 1, np.int64)
    for k in range(n):
        start[bucket[k] + 1] += 1
    for b in range(rows * cols):
        start[b + 1] += start[b]
    return order, start


@numba.njit(cache=True)
def search_by_projection_kernel(
    proj_uv: np.ndarray,
    proj_desc: np.ndarray,
    radius: np.ndarray,
    kp_uv: np.ndarray,
    kp_desc: np.ndarray,
    max_dist: int,
    ratio: float,
) -> np.ndarray:
    """(point, keypoint) pairs: per projected point the keypoint within its radius with the closest descriptor
    (ties: the lower keypoint index), kept if within ``max_dist`` and below ``ratio`` x the second closest;
    then each keypoint keeps its closest point (ties: the lower point index). Sorted by keypoint."""
    m, n = proj_uv.shape[0], kp_uv.shape[0]
    out = np.zeros((0, 2), np.int64)
    if m == 0 or n == 0:
        return out
    cell = max(1.0, radius.max())
    x_max, y_max = 1.0, 1.0
    for k in range(n):
        x_max = max(x_max, kp_uv[k, 0])
        y_max = max(y_max, kp_uv[k, 1])
    cols, rows = int(x_max // cell) + 1, int(y_max // cell) + 1
    order, start = _grid_order(kp_uv, cell, cols, rows)
    best_k = np.full(m, -1, np.int64)
    best_d = np.zeros(m, np.int64)
    for p in range(m):
        u, v, r = proj_uv[p, 0], proj_uv[p, 1], radius[p]
        r2 = r * r
        c0, c1 = max(int((u - r) // cell), 0), min(int((u + r) // cell), cols - 1)
        r0, r1 = max(int((v - r) // cell), 0), min(int((v + r) // cell), rows - 1)
        b_d, b_k, s_d = NO_SECOND, -1, NO_SECOND
        for rr in range(r0, r1 + 1):
            for cc in range(c0, c1 + 1):
                b = rr * cols + cc
                for j in range(start[b], start[b + 1]):
                    k = order[j]
                    du, dv = float(kp_uv[k, 0]) - u, float(kp_uv[k, 1]) - v
                    if du * du + dv * dv > r2:
                        continue
                    d = _hamming(proj_desc[p], kp_desc[k])
                    if d < b_d or (d == b_d and k < b_k):
                        s_d = b_d
                        b_d, b_k = d, k
                    elif d < s_d:
                        s_d = d
        if b_k >= 0 and b_d <= max_dist and b_d < ratio * s_d:
            best_k[p], best_d[p] = b_k, b_d
    owner = np.full(n, -1, np.int64)
    for p in range(m):  # ascending p: a tie keeps the lower point index
        k = best_k[p]
        if k >= 0 and (owner[k] < 0 or best_d[p] < best_d[owner[k]]):
            owner[k] = p
    return _defined_pairs(owner, True)


@numba.njit(cache=True)
def _defined_pairs(of: np.ndarray, value_first: bool) -> np.ndarray:
    """(index, of[index]) rows (or (of[index], index) with ``value_first``) where ``of`` is >= 0, by index."""
    count = 0
    for i in range(of.shape[0]):
        count += of[i] >= 0
    out = np.empty((count, 2), np.int64)
    k = 0
    for i in range(of.shape[0]):
        if of[i] >= 0:
            out[k, 0], out[k, 1] = (of[i], i) if value_first else (i, of[i])
            k += 1
    return out


@intrinsic
def _popcount64(typingctx, x):
    """The set bits of a uint64 (LLVM's ctpop: one POPCNT instruction where the CPU has it)."""
    sig = types.uint64(types.uint64)

    def codegen(context, builder, signature, args):
        return builder.ctpop(args[0])

    return sig, codegen


@numba.njit(cache=True)
def ratio_match_kernel(query: np.ndarray, train: np.ndarray, ratio: float, max_dist: int) -> np.ndarray:
    """Brute-force nearest neighbours of (n, 4) uint64 descriptors (32 bytes each) under the Hamming distance:
    (query, train) pairs, in query order, whose nearest train descriptor is within ``max_dist`` and below
    ``ratio`` x the second nearest (what OpenCV's ``knnMatch(k=2)`` and Lowe's test give: with ``ratio`` < 1 a
    pair that passes has a unique nearest, so ties cannot order it differently)."""
    n, m = query.shape[0], train.shape[0]
    best = np.full(n, -1, np.int64)
    for i in range(n):
        b_d, b_j, s_d = NO_SECOND, -1, NO_SECOND
        q0, q1, q2, q3 = query[i, 0], query[i, 1], query[i, 2], query[i, 3]
        for j in range(m):
            d = np.int64(
                _popcount64(q0 ^ train[j, 0])
                + _popcount64(q1 ^ train[j, 1])
                + _popcount64(q2 ^ train[j, 2])
                + _popcount64(q3 ^ train[j, 3])
            )
            if d < b_d:
                s_d, b_d, b_j = b_d, d, j
            elif d < s_d:
                s_d = d
        if b_j >= 0 and s_d != NO_SECOND and b_d <= max_dist and b_d < ratio * s_d:
            best[i] = b_j
    return _defined_pairs(best, False)


@numba.njit(cache=True)
def gauss_newton_system(
    T_cw: np.ndarray,
    points_w: np.ndarray,
    uv: np.ndarray,
    u_right: np.ndarray,
    sigma2: np.ndarray,
    inlier: np.ndarray,
    fx: float,
    fy: float,
    cx: float,
    cy: float,
    bf: float,
    robust: bool,
    chi2_mono: float,
    chi2_stereo: float,
) -> tuple[np.ndarray, np.ndarray]:
    """H = sum w J^T J and g = sum w J^T r of the stereo / monocular reprojection errors at ``T_cw``, over
    the inliers (left-multiplied twist [omega, v]; w: inverse variance, times a Huber weight if ``robust``)."""
    H = np.zeros((6, 6))
    g = np.zeros(6)
    J = np.zeros((3, 6))
    r = np.zeros(3)
    for i in range(points_w.shape[0]):
        if not inlier[i]:
            continue
        X, Y, Z = points_w[i, 0], points_w[i, 1], points_w[i, 2]
        x = T_cw[0, 0] * X + T_cw[0, 1] * Y + T_cw[0, 2] * Z + T_cw[0, 3]
        y = T_cw[1, 0] * X + T_cw[1, 1] * Y + T_cw[1, 2] * Z + T_cw[1, 3]
        z_raw = T_cw[2, 0] * X + T_cw[2, 1] * Y + T_cw[2, 2] * Z + T_cw[2, 3]
        iz = 1.0 / max(z_raw, 1e-6)  # the projection clamps depth; the rotation Jacobian uses the point as is
        iz2 = iz * iz
        u = fx * x * iz + cx
        stereo = u_right[i] >= 0
        r[0] = u - uv[i, 0]
        r[1] = fy * y * iz + cy - uv[i, 1]
        r[2] = (u - bf * iz) - u_right[i] if stereo else 0.0
        info = 1.0 / sigma2[i]
        w = info
        if robust:
            chi2 = (r[0] * r[0] + r[1] * r[1] + r[2] * r[2]) * info
            th = chi2_stereo if stereo else chi2_mono
            if chi2 > th:
                w *= np.sqrt(th / max(chi2, 1e-12))
        # J_proj (3x3) @ [-skew(pc) | I]
        a0, a2 = fx * iz, -fx * x * iz2
        b1, b2 = fy * iz, -fy * y * iz2
        rows = 3 if stereo else 2
        for row in range(rows):
            if row == 0:
                p0, p1, p2 = a0, 0.0, a2
            elif row == 1:
                p0, p1, p2 = 0.0, b1, b2
            else:
                p0, p1, p2 = a0, 0.0, -(fx * x - bf) * iz2
            # -skew(pc) columns: d(pc)/d(omega) = [[0, z, -y], [-z, 0, x], [y, -x, 0]]
            J[row, 0] = p1 * -z_raw + p2 * y
            J[row, 1] = p0 * z_raw + p2 * -x
            J[row, 2] = p0 * -y + p1 * x
            J[row, 3], J[row, 4], J[row, 5] = p0, p1, p2
        for row in range(rows, 3):
            for c in range(6):
                J[row, c] = 0.0
        for a in range(6):
            ga = 0.0
            for row in range(3):
                ga += J[row, a] * r[row]
            g[a] += w * ga
            for b in range(a, 6):
                h = 0.0
                for row in range(3):
                    h += J[row, a] * J[row, b]
                H[a, b] += w * h
    for a in range(6):
        for b in range(a):
            H[a, b] = H[b, a]
    return H, g


@numba.njit(cache=True)
def vocabulary_words_kernel(
    descriptors: np.ndarray, node_desc: np.ndarray, child_start: np.ndarray, child_ids: np.ndarray, is_leaf: np.ndarray
) -> np.ndarray:
    """The leaf each descriptor reaches descending a vocabulary tree by the closest child at each level (the
    first of equally close children, as ``argmin``); the children of node n are ``child_ids[child_start[n]:
    child_start[n + 1]]``."""
    out = np.empty(descriptors.shape[0], np.int64)
    for i in range(descriptors.shape[0]):
        node = 0
        while not is_leaf[node]:
            best, best_d = -1, 1 << 30
            for j in range(child_start[node], child_start[node + 1]):
                d = _hamming(descriptors[i], node_desc[child_ids[j]])
                if d < best_d:
                    best, best_d = child_ids[j], d
            node = best
        out[i] = node
    return out


@numba.njit(cache=True)
def distinctive_index(descs: np.ndarray) -> int:
    """ORB-SLAM's distinctive descriptor of a map point: the row of ``descs`` (its observations) with the least
    median Hamming distance to all rows (``np.median``'s value, the first of equal ones, as ``argmin``)."""
    n = descs.shape[0]
    row = np.empty(n, np.float64)
    best, best_median = 0, np.inf
    for i in range(n):
        for j in range(n):
            row[j] = _hamming(descs[i], descs[j])
        s = np.sort(row)
        median = s[n // 2] if n % 2 else (s[n // 2 - 1] + s[n // 2]) / 2.0
        if median < best_median:
            best, best_median = i, median
    return best
