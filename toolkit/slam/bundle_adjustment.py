"""Local bundle adjustment in GTSAM (ORB-SLAM2's LocalBundleAdjustment, as a factor graph).

Variables: the poses ``X(k)`` (``T_world_camera``, GTSAM's convention: the camera looks along +z) of the
keyframes in the window and the positions ``L(j)`` of every map point they see. Factors:

* ``GenericStereoFactor3D`` for an observation with depth: the RGB-D measurement as a stereo point
  ``(u, u - bf / depth, v)`` with a virtual baseline, exactly ORB-SLAM2's RGB-D edge;
* ``GenericProjectionFactorCal3_S2`` for an observation without depth;
* keyframes outside the window that also see those points enter with ``NonlinearEqualityPose3``
  (fixed), as do the oldest window keyframe when nothing else anchors the gauge.

Noise: isotropic, sigma = ``pixel_sigma`` x 1.2^octave pixels, inside a Huber kernel with ORB-SLAM's
thresholds (sqrt 7.815 stereo, sqrt 5.991 mono). Optimiser: Levenberg-Marquardt (batch; the window is
small, and LM re-linearises every iteration, which iSAM2 would only do lazily). Observations whose
chi-square stays above the threshold afterwards are removed from the map.
"""

from __future__ import annotations

import math

import gtsam
import numpy as np
from gtsam.symbol_shorthand import L, X

from toolkit.slam.camera import PinholeCamera
from toolkit.slam.map import Map
from toolkit.slam.pose import CHI2_MONO, CHI2_STEREO

HUBER_STEREO = math.sqrt(CHI2_STEREO)
HUBER_MONO = math.sqrt(CHI2_MONO)


def _noise(dim: int, sigma: float, huber: float):
    base = gtsam.noiseModel.Isotropic.Sigma(dim, sigma)
    return gtsam.noiseModel.Robust.Create(gtsam.noiseModel.mEstimator.Huber.Create(huber), base)


def local_bundle_adjustment(
    slam_map: Map,
    window: list[int],
    camera: PinholeCamera,
    scale_factor: float,
    pixel_sigma: float = 1.0,
    iterations: int = 8,
) -> dict:
    """Optimise the window's poses and points in place; returns statistics."""
    point_ids = slam_map.points_of(window)
    window_set = set(window)
    fixed = set()
    for pid in point_ids:
        fixed.update(k for k in slam_map.points[pid].observations if k not in window_set and k in slam_map.keyframes)
    if not fixed:
        fixed = {min(window)}
        window_set.discard(min(window))
    K_stereo = gtsam.Cal3_S2Stereo(camera.fx, camera.fy, 0.0, camera.cx, camera.cy, camera.baseline)
    K_mono = gtsam.Cal3_S2(camera.fx, camera.fy, 0.0, camera.cx, camera.cy)
    graph, values = gtsam.NonlinearFactorGraph(), gtsam.Values()
    for k in window_set | fixed:
        pose = gtsam.Pose3(slam_map.keyframes[k].T_wc)
        values.insert(X(k), pose)
        if k in fixed:
            graph.add(gtsam.NonlinearEqualityPose3(X(k), pose))
    noise_cache: dict[tuple[int, int], object] = {}
    edges = []
    for pid in point_ids:
        p = slam_map.points[pid]
        obs = [(k, i) for k, i in p.observations.items() if k in window_set or k in fixed]
        if not obs:
            continue
        values.insert(L(pid), gtsam.Point3(p.position))
        for k, i in obs:
            f = slam_map.keyframes[k].features
            u, v = float(f.uv[i, 0]), float(f.uv[i, 1])
            octave = int(f.octave[i])
            z = float(f.depth[i])
            stereo = z > 0
            key = (octave, 3 if stereo else 2)
            if key not in noise_cache:
                noise_cache[key] = _noise(
                    key[1], pixel_sigma * scale_factor**octave, HUBER_STEREO if stereo else HUBER_MONO
                )
            if stereo:
                graph.add(
                    gtsam.GenericStereoFactor3D(
                        gtsam.StereoPoint2(u, u - camera.bf / z, v), noise_cache[key], X(k), L(pid), K_stereo
                    )
                )
            else:
                graph.add(
                    gtsam.GenericProjectionFactorCal3_S2(gtsam.Point2(u, v), noise_cache[key], X(k), L(pid), K_mono)
                )
            edges.append((pid, k, i, stereo, octave))
    if not edges:
        return {"keyframes": 0, "points": 0, "removed": 0}
    params = gtsam.LevenbergMarquardtParams()
    params.setMaxIterations(iterations)
    try:
        result = gtsam.LevenbergMarquardtOptimizer(graph, values, params).optimize()
    except RuntimeError:  # an indeterminate system (e.g. a point seen once, far away): keep the map as it was
        return {"keyframes": 0, "points": 0, "removed": 0, "failed": True}
    for k in window_set:
        slam_map.keyframes[k].T_wc = result.atPose3(X(k)).matrix()
    for pid in point_ids:
        if result.exists(L(pid)):
            slam_map.points[pid].position = np.asarray(result.atPoint3(L(pid)))
    removed = _remove_outliers(slam_map, edges, camera, scale_factor, pixel_sigma)
    return {
        "keyframes": len(window_set),
        "fixed": len(fixed),
        "points": len(point_ids),
        "edges": len(edges),
        "removed": removed,
    }


def _remove_outliers(slam_map: Map, edges: list, camera: PinholeCamera, scale_factor: float, pixel_sigma: float) -> int:
    removed = 0
    for pid, k, i, stereo, octave in edges:
        p, kf = slam_map.points.get(pid), slam_map.keyframes[k]
        if p is None:
            continue
        T_cw = np.linalg.inv(kf.T_wc)
        pc = T_cw[:3, :3] @ p.position + T_cw[:3, 3]
        if pc[2] <= 0:
            chi2 = np.inf
        else:
            u = camera.fx * pc[0] / pc[2] + camera.cx
            v = camera.fy * pc[1] / pc[2] + camera.cy
            f = kf.features
            r = [u - f.uv[i, 0], v - f.uv[i, 1]]
            if stereo:
                r.append((u - camera.bf / pc[2]) - (f.uv[i, 0] - camera.bf / f.depth[i]))
            chi2 = float(np.dot(r, r)) / (pixel_sigma * scale_factor**octave) ** 2
        if chi2 > (CHI2_STEREO if stereo else CHI2_MONO):
            p.observations.pop(k, None)
            if kf.point_ids[i] == pid:
                kf.point_ids[i] = -1
            removed += 1
            if not p.observations:
                slam_map.erase_point(pid)
    return removed
