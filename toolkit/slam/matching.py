"""Binary descriptor matching: Hamming distances, brute-force ratio matching, search by projection."""

from __future__ import annotations

import numpy as np

from toolkit.slam.kernels import POPCOUNT, ratio_match_kernel, search_by_projection_kernel

TH_HIGH = 100  # ORB-SLAM's descriptor distance thresholds
TH_LOW = 50


def hamming(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise Hamming distance of two (n, 32) uint8 arrays."""
    return POPCOUNT[np.bitwise_xor(a, b)].sum(axis=1, dtype=np.int32)


def hamming_matrix(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """All-pairs Hamming distances (len(a), len(b)): a popcount table for small sets (a map point's few
    observations), |a| + |b| - 2 a.b over the unpacked bits (a matrix product) for large ones."""
    if len(a) * len(b) <= 4096:
        return POPCOUNT[np.bitwise_xor(a[:, None], b[None])].sum(-1, dtype=np.int32)
    A = np.unpackbits(np.ascontiguousarray(a, np.uint8), axis=1).astype(np.float32)
    B = np.unpackbits(np.ascontiguousarray(b, np.uint8), axis=1).astype(np.float32)
    return np.rint(A.sum(1)[:, None] + B.sum(1)[None, :] - 2.0 * (A @ B.T)).astype(np.int32)


def rotation_consistent(angle_a: np.ndarray, angle_b: np.ndarray, bins: int = 30, keep: int = 3) -> np.ndarray:
    """ORB-SLAM's orientation check: true matches share one rotation between the two views, so keep only
    matches whose keypoint angle difference falls in the ``keep`` most populated of ``bins`` bins."""
    if len(angle_a) == 0:
        return np.zeros(0, bool)
    diff = np.mod(np.asarray(angle_a) - np.asarray(angle_b), 360.0)
    b = np.minimum((diff * bins / 360.0).astype(int), bins - 1)
    counts = np.bincount(b, minlength=bins)
    top = np.argsort(-counts)[:keep]
    top = top[counts[top] >= 0.1 * counts[top[0]]]  # ORB-SLAM drops bins far smaller than the largest
    return np.isin(b, top)


def match_ratio(query: np.ndarray, train: np.ndarray, ratio: float = 0.8, max_dist: int = TH_HIGH) -> np.ndarray:
    """Mutual-best brute-force matches passing Lowe's ratio test: array of (query_idx, train_idx)."""
    if len(query) < 2 or len(train) < 2:
        return np.zeros((0, 2), int)
    # compiled (POPCNT on 64-bit words): the same pairs as OpenCV's knnMatch(k=2) and the ratio test, a third to a
    # fifth of its time, most of which went to building a DMatch object per neighbour
    pairs = ratio_match_kernel(_words(query), _words(train), float(ratio), int(max_dist)).astype(int)
    if not len(pairs):
        return np.zeros((0, 2), int)
    # one query per train descriptor: keep the closest
    d = hamming(query[pairs[:, 0]], train[pairs[:, 1]])
    order = np.lexsort((d, pairs[:, 1]))
    first = np.r_[True, pairs[order[1:], 1] != pairs[order[:-1], 1]]
    return pairs[order[first]]


def _words(desc: np.ndarray) -> np.ndarray:
    """(n, 32) uint8 descriptors as (n, 4) uint64 words."""
    if desc.ndim != 2 or desc.shape[1] != 32:
        raise ValueError(f"ORB descriptors are (n, 32) bytes, got an array of shape {desc.shape}")
    return np.ascontiguousarray(desc, np.uint8).view(np.uint64)


def search_by_projection(
    proj_uv: np.ndarray,
    proj_desc: np.ndarray,
    radius: np.ndarray,
    kp_uv: np.ndarray,
    kp_desc: np.ndarray,
    max_dist: int = TH_HIGH,
    ratio: float = 0.9,
) -> np.ndarray:
    """Match projected map points to keypoints within ``radius`` pixels (per point).

    Returns (point_idx, keypoint_idx) pairs; each keypoint is used at most once (closest descriptor).
    """
    if len(proj_uv) == 0 or len(kp_uv) == 0:
        return np.zeros((0, 2), int)
    return search_by_projection_kernel(
        np.ascontiguousarray(proj_uv, np.float64),
        np.ascontiguousarray(proj_desc, np.uint8),
        np.ascontiguousarray(np.broadcast_to(radius, len(proj_uv)), np.float64),
        np.ascontiguousarray(kp_uv, np.float64),
        np.ascontiguousarray(kp_desc, np.uint8),
        int(max_dist),
        float(ratio),
    )
