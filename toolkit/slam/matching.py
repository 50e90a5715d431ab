"""Binary descriptor matching: Hamming distances, brute-force ratio matching, search by projection."""

from __future__ import annotations

import cv2
import numpy as np
from scipy.spatial import cKDTree

_POPCOUNT = np.array([bin(i).count("1") for i in range(256)], np.uint8)

TH_HIGH = 100  # ORB-SLAM's descriptor distance thresholds
TH_LOW = 50


def hamming(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise Hamming distance of two (n, 32) uint8 arrays."""
    return _POPCOUNT[np.bitwise_xor(a, b)].sum(axis=1, dtype=np.int32)


def hamming_matrix(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """All-pairs Hamming distances (len(a), len(b)), as |a| + |b| - 2 a.b over the unpacked bits."""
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
    bf = cv2.BFMatcher(cv2.NORM_HAMMING)
    pairs = []
    for m in bf.knnMatch(query, train, k=2):
        if len(m) == 2 and m[0].distance < ratio * m[1].distance and m[0].distance <= max_dist:
            pairs.append((m[0].queryIdx, m[0].trainIdx))
    if not pairs:
        return np.zeros((0, 2), int)
    pairs = np.array(pairs, int)
    # one query per train descriptor: keep the closest
    d = hamming(query[pairs[:, 0]], train[pairs[:, 1]])
    order = np.lexsort((d, pairs[:, 1]))
    first = np.r_[True, pairs[order[1:], 1] != pairs[order[:-1], 1]]
    return pairs[order[first]]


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
    tree = cKDTree(kp_uv)
    cand = tree.query_ball_point(proj_uv, radius)
    pi = np.repeat(np.arange(len(cand)), [len(c) for c in cand])
    if len(pi) == 0:
        return np.zeros((0, 2), int)
    ki = np.concatenate([np.asarray(c, int) for c in cand])
    d = hamming(proj_desc[pi], kp_desc[ki])
    # best and second best per point
    order = np.lexsort((d, pi))
    pi, ki, d = pi[order], ki[order], d[order]
    first = np.r_[True, pi[1:] != pi[:-1]]
    idx_first = np.flatnonzero(first)
    second = np.full(len(idx_first), np.iinfo(np.int32).max)
    has2 = np.r_[idx_first[1:], len(pi)] - idx_first > 1
    second[has2] = d[idx_first[has2] + 1]
    best_p, best_k, best_d = pi[idx_first], ki[idx_first], d[idx_first]
    ok = (best_d <= max_dist) & (best_d < ratio * second)
    best_p, best_k, best_d = best_p[ok], best_k[ok], best_d[ok]
    if len(best_p) == 0:
        return np.zeros((0, 2), int)
    order = np.lexsort((best_d, best_k))
    uniq = np.r_[True, best_k[order][1:] != best_k[order][:-1]]
    keep = order[uniq]
    return np.stack([best_p[keep], best_k[keep]], axis=1)
