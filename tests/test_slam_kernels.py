"""The compiled tracking loops against plain numpy references of the same definitions."""

from __future__ import annotations

import numpy as np
import pytest

from toolkit.se3 import exp_se3
from toolkit.slam.camera import PinholeCamera
from toolkit.slam.kernels import gauss_newton_system
from toolkit.slam.matching import hamming, search_by_projection
from toolkit.slam.pose import CHI2_MONO, CHI2_STEREO, observations, refine_pose


def _search_reference(proj_uv, proj_desc, radius, kp_uv, kp_desc, max_dist=100, ratio=0.9):
    """Brute force: every point against every keypoint; ties go to the lower index."""
    best = {}
    for p in range(len(proj_uv)):
        near = np.flatnonzero(((kp_uv.astype(float) - proj_uv[p]) ** 2).sum(1) <= radius[p] ** 2)
        if not len(near):
            continue
        d = hamming(np.repeat(proj_desc[p : p + 1], len(near), 0), kp_desc[near])
        order = np.lexsort((near, d))
        b, second = d[order[0]], d[order[1]] if len(near) > 1 else np.iinfo(np.int32).max
        if b <= max_dist and b < ratio * second:
            k = int(near[order[0]])
            if k not in best or b < best[k][1]:
                best[k] = (p, b)
    return np.array([(best[k][0], k) for k in sorted(best)], int).reshape(-1, 2)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_search_by_projection_matches_a_brute_force_search(seed):
    rng = np.random.default_rng(seed)
    kp_uv = rng.uniform(0, [640, 480], (400, 2)).astype(np.float32)
    kp_desc = rng.integers(0, 256, (400, 32), dtype=np.uint8)
    # projected points near keypoints, their descriptors a few bits off (and some far from everything)
    src = rng.integers(0, 400, 300)
    proj_uv = kp_uv[src] + rng.normal(0, 4, (300, 2))
    proj_desc = kp_desc[src].copy()
    flips = rng.integers(0, 32, (300, 3))
    for j in range(3):
        proj_desc[np.arange(300), flips[:, j]] ^= np.uint8(1 << j)
    proj_desc[:40] = rng.integers(0, 256, (40, 32), dtype=np.uint8)
    radius = rng.choice([7.0, 14.0], 300)
    got = search_by_projection(proj_uv, proj_desc, radius, kp_uv, kp_desc)
    ref = _search_reference(proj_uv, proj_desc, radius, kp_uv, kp_desc)
    assert len(got) > 150
    np.testing.assert_array_equal(got, ref)


def _system_reference(T_cw, obs, camera, robust):
    """The numpy Gauss-Newton system of the refinement (per-point Jacobians, einsum)."""
    pc = obs.points_w @ T_cw[:3, :3].T + T_cw[:3, 3]
    z = np.maximum(pc[:, 2], 1e-6)
    u = camera.fx * pc[:, 0] / z + camera.cx
    v = camera.fy * pc[:, 1] / z + camera.cy
    stereo = obs.u_right >= 0
    r = np.stack([u - obs.uv[:, 0], v - obs.uv[:, 1], np.where(stereo, u - camera.bf / z - obs.u_right, 0.0)], 1)
    info = 1.0 / obs.sigma2
    chi2 = (r**2).sum(1) * info
    th = np.where(stereo, CHI2_STEREO, CHI2_MONO)
    w = (np.where(chi2 <= th, 1.0, np.sqrt(th / chi2)) if robust else 1.0) * info
    n, x, y = len(z), pc[:, 0], pc[:, 1]
    Jp = np.zeros((n, 3, 3))
    Jp[:, 0] = np.stack([camera.fx / z, 0 * z, -camera.fx * x / z**2], 1)
    Jp[:, 1] = np.stack([0 * z, camera.fy / z, -camera.fy * y / z**2], 1)
    Jp[:, 2] = np.stack([camera.fx / z, 0 * z, -(camera.fx * x - camera.bf) / z**2], 1)
    Jp[~stereo, 2] = 0.0
    S = np.zeros((n, 3, 3))
    S[:, 0, 1], S[:, 0, 2], S[:, 1, 2] = pc[:, 2], -pc[:, 1], pc[:, 0]
    S[:, 1, 0], S[:, 2, 0], S[:, 2, 1] = -pc[:, 2], pc[:, 1], -pc[:, 0]
    J = Jp @ np.concatenate([S, np.broadcast_to(np.eye(3), (n, 3, 3))], 2)
    return np.einsum("nij,n,nik->jk", J, w, J), np.einsum("nij,n,ni->j", J, w, r)


def _scene(seed, n=300):
    rng = np.random.default_rng(seed)
    camera = PinholeCamera(525.0, 525.0, 319.5, 239.5, 640, 480, baseline=0.6)
    P = np.c_[rng.uniform(-2, 2, (n, 2)), rng.uniform(1, 6, n)]
    uv = np.c_[camera.fx * P[:, 0] / P[:, 2] + camera.cx, camera.fy * P[:, 1] / P[:, 2] + camera.cy]
    uv += rng.normal(0, 0.7, uv.shape)
    depth = np.where(rng.random(n) < 0.8, P[:, 2] + rng.normal(0, 0.01, n), 0.0)
    uv[:20] += rng.normal(0, 30, (20, 2))  # outliers
    obs = observations(P, uv, depth, rng.integers(0, 8, n), camera, 1.2)
    return camera, obs


@pytest.mark.parametrize("robust", [True, False])
def test_gauss_newton_system_matches_the_numpy_jacobians(robust):
    camera, obs = _scene(0)
    T = exp_se3(np.array([0.02, -0.03, 0.01, 0.05, -0.02, 0.04]))
    inlier = np.ones(len(obs.uv), bool)
    H, g = gauss_newton_system(
        T, obs.points_w, obs.uv, obs.u_right, obs.sigma2, inlier, camera.fx, camera.fy, camera.cx, camera.cy,
        camera.bf, robust, CHI2_MONO, CHI2_STEREO,
    )  # fmt: skip
    H_ref, g_ref = _system_reference(T, obs, camera, robust)
    np.testing.assert_allclose(H, H_ref, rtol=1e-9, atol=1e-6)
    np.testing.assert_allclose(g, g_ref, rtol=1e-9, atol=1e-6)


def test_refinement_recovers_the_pose_and_flags_the_outliers():
    camera, obs = _scene(1)
    T_true = np.eye(4)
    T, inlier = refine_pose(exp_se3(np.array([0.03, 0.02, -0.02, 0.08, 0.05, -0.06])), obs, camera)
    assert np.abs(T - T_true).max() < 5e-3
    assert not inlier[:20].any() or inlier[:20].sum() <= 2
    assert inlier[20:].mean() > 0.95


def test_the_compiled_vocabulary_descent_reaches_the_leaves_of_the_numpy_one():
    """Vocabulary.words (compiled) against the level-by-level numpy descent it replaced, on the shipped
    vocabulary, with ties (duplicated descriptors) included."""
    from toolkit.slam.matching import hamming_matrix
    from toolkit.slam.vocabulary import DEFAULT_VOCABULARY, Vocabulary

    voc = Vocabulary.load(DEFAULT_VOCABULARY)
    rng = np.random.default_rng(0)
    desc = np.r_[rng.integers(0, 256, (500, 32), dtype=np.uint8), voc.desc[1:60]]
    node = np.zeros(len(desc), int)
    active = ~voc.is_leaf[node]
    while active.any():
        for n in np.unique(node[active]):
            sel = np.flatnonzero((node == n) & active)
            ch = voc.children_arr[n]
            node[sel] = ch[np.argmin(hamming_matrix(desc[sel], voc.desc[ch]), axis=1)]
        active = ~voc.is_leaf[node]
    assert np.array_equal(voc.words(desc), node) and voc.is_leaf[node].all()
    assert voc.words(desc[:0]).shape == (0,)


def test_the_compiled_distinctive_descriptor_is_the_numpy_medoid():
    """Map.update_descriptor's choice (compiled) against np.median / argmin, ties and even counts included."""
    from toolkit.slam.kernels import distinctive_index
    from toolkit.slam.matching import hamming_matrix

    rng = np.random.default_rng(1)
    for n in range(3, 12):
        for _ in range(20):
            descs = rng.integers(0, 256, (n, 32), dtype=np.uint8)
            descs[rng.integers(n)] = descs[0]  # a repeated observation: equal medians
            expected = int(np.argmin(np.median(hamming_matrix(descs, descs), axis=1)))
            assert distinctive_index(descs) == expected


def _opencv_ratio_pairs(query: np.ndarray, train: np.ndarray, ratio: float, max_dist: int) -> np.ndarray:
    """What match_ratio's first pass was: OpenCV's brute-force knnMatch(k=2) and Lowe's ratio test."""
    import cv2

    pairs = [
        (m[0].queryIdx, m[0].trainIdx)
        for m in cv2.BFMatcher(cv2.NORM_HAMMING).knnMatch(query, train, k=2)
        if len(m) == 2 and m[0].distance < ratio * m[1].distance and m[0].distance <= max_dist
    ]
    return np.array(pairs, int).reshape(-1, 2)


@pytest.mark.parametrize("n_train", [2, 3, 40, 700])
def test_the_compiled_ratio_match_gives_opencvs_knn_pairs(n_train):
    """Noisy copies of train descriptors (true matches), random ones (none) and exact duplicates in train
    (ties: the ratio test must reject them)."""
    from toolkit.slam.kernels import ratio_match_kernel

    rng = np.random.default_rng(n_train)
    train = rng.integers(0, 256, (n_train, 32), dtype=np.uint8)
    if n_train > 3:
        train[1] = train[0]
    query = train[rng.integers(0, n_train, 400)]
    noise = (rng.random(query.shape) < 0.04) * rng.integers(1, 256, query.shape)
    query = (query ^ noise).astype(np.uint8)
    query[:100] = rng.integers(0, 256, (100, 32), dtype=np.uint8)
    words = [np.ascontiguousarray(a).view(np.uint64) for a in (query, train)]
    for ratio, max_dist in ((0.8, 100), (0.6, 50)):
        got = ratio_match_kernel(*words, ratio, max_dist)
        want = _opencv_ratio_pairs(query, train, ratio, max_dist)
        assert len(want) > 0 and np.array_equal(got, want)
