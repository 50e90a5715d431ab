"""Local bundle adjustment in GTSAM (ORB-SLAM2's LocalBundleAdjustment, as a factor graph).

Variables: the poses ``X(k)`` (``T_world_camera``, GTSAM's convention: the camera looks along +z) of the
keyframes in the window and the positions ``L(j)`` of every map point they see. Factors:

* ``GenericStereoFactor3D`` for an observation with depth: the RGB-D measurement as a stereo point
  ``(u, u - bf / depth, v)`` with a virtual baseline, exactly ORB-SLAM2's RGB-D edge;
* ``GenericProjectionFactorCal3_S2`` for an observation without depth;
* keyframes outside the window that also see those points enter with a stiff ``PriorFactorPose3``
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

from toolkit.se3 import rotation_angle
from toolkit.slam.camera import PinholeCamera
from toolkit.slam.map import Map
from toolkit.slam.pose import CHI2_MONO, CHI2_STEREO

HUBER_STEREO = math.sqrt(CHI2_STEREO)
HUBER_MONO = math.sqrt(CHI2_MONO)
MIN_OBS = 2  # observations a point needs to enter the optimisation
MIN_SUPPORT = 20  # shared points a window keyframe needs to be optimised (else it is held fixed)
MAX_STEP_M, MAX_STEP_DEG = 0.15, 8.0  # larger keyframe moves are rejected as divergence
# fixed keyframes: a stiff prior, not NonlinearEqualityPose3, whose hard constraint made LM report an
# indeterminate system and return the window unchanged in about one BA in four
FIXED_POSE_NOISE = gtsam.noiseModel.Isotropic.Sigma(6, 1e-6)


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
    window_set = set(window)
    # a point seen by one keyframe only constrains its own position, not the poses: leave it out (3x fewer
    # variables in a typical window); its position follows its keyframe after the optimisation
    point_ids = [pid for pid in slam_map.points_of(window) if len(slam_map.points[pid].observations) >= MIN_OBS]
    # a keyframe with few shared points is poorly constrained: hold it fixed rather than let it drift
    support = {k: 0 for k in window_set}
    for pid in point_ids:
        for k in slam_map.points[pid].observations:
            if k in support:
                support[k] += 1
    window_set = {k for k, n in support.items() if n >= MIN_SUPPORT}
    fixed = {k for k in support if k not in window_set}
    for pid in point_ids:
        fixed.update(k for k in slam_map.points[pid].observations if k not in window_set and k in slam_map.keyframes)
    if not window_set:
        return {"keyframes": 0, "points": 0, "removed": 0}
    if not fixed:
        fixed = {min(window_set)}
        window_set.discard(min(window_set))
    K_stereo = gtsam.Cal3_S2Stereo(camera.fx, camera.fy, 0.0, camera.cx, camera.cy, camera.baseline)
    K_mono = gtsam.Cal3_S2(camera.fx, camera.fy, 0.0, camera.cx, camera.cy)
    graph, values = gtsam.NonlinearFactorGraph(), gtsam.Values()
    for k in window_set | fixed:
        pose = gtsam.Pose3(slam_map.keyframes[k].T_wc)
        values.insert(X(k), pose)
        if k in fixed:
            graph.add(gtsam.PriorFactorPose3(X(k), pose, FIXED_POSE_NOISE))
    noise_cache: dict[tuple[int, int], object] = {}
    # per keyframe, its keypoints as Python floats once (not one numpy scalar conversion per observation)
    kp = {
        k: (f.uv[:, 0].tolist(), f.uv[:, 1].tolist(), f.octave.tolist(), f.depth.tolist())
        for k in window_set | fixed
        for f in (slam_map.keyframes[k].features,)
    }
    bf = camera.bf
    edges = []
    for pid in point_ids:
        p = slam_map.points[pid]
        obs = [(k, i) for k, i in p.observations.items() if k in kp]
        if not obs:
            continue
        values.insert(L(pid), gtsam.Point3(p.position))
        for k, i in obs:
            us, vs, octaves, depths = kp[k]
            u, v, octave, z = us[i], vs[i], octaves[i], depths[i]
            stereo = z > 0
            key = (octave, 3 if stereo else 2)
            noise = noise_cache.get(key)
            if noise is None:
                noise = noise_cache[key] = _noise(
                    key[1], pixel_sigma * scale_factor**octave, HUBER_STEREO if stereo else HUBER_MONO
                )
            if stereo:
                measured = gtsam.StereoPoint2(u, u - bf / z, v)
                graph.add(gtsam.GenericStereoFactor3D(measured, noise, X(k), L(pid), K_stereo))
            else:
                graph.add(gtsam.GenericProjectionFactorCal3_S2(gtsam.Point2(u, v), noise, X(k), L(pid), K_mono))
            edges.append((pid, k, i, stereo, octave, u, v, z))
    if not edges:
        return {"keyframes": 0, "points": 0, "removed": 0}
    params = gtsam.LevenbergMarquardtParams()
    params.setMaxIterations(iterations)
    try:
        optimizer = gtsam.LevenbergMarquardtOptimizer(graph, values, params)
        result = optimizer.optimize()
    except RuntimeError:  # an indeterminate system (e.g. a point seen once, far away): keep the map as it was
        return {"keyframes": 0, "points": 0, "removed": 0, "failed": True}
    for k in window_set:  # a jump this large is a failed optimisation, not a correction: keep the map
        d = np.linalg.inv(slam_map.keyframes[k].T_wc) @ result.atPose3(X(k)).matrix()
        if np.linalg.norm(d[:3, 3]) > MAX_STEP_M or rotation_angle(d[:3, :3]) > np.radians(MAX_STEP_DEG):
            return {"keyframes": 0, "points": 0, "removed": 0, "rejected": True}
    optimised = set(point_ids)
    for k in window_set:
        kf = slam_map.keyframes[k]
        new = result.atPose3(X(k)).matrix()
        correction = new @ np.linalg.inv(kf.T_wc)
        kf.T_wc = new
        for pid in kf.point_ids:  # points left out (seen by this keyframe only) move with it
            p = slam_map.points.get(int(pid)) if pid >= 0 else None
            if p is not None and pid not in optimised and p.ref_kf == k:
                p.position = correction[:3, :3] @ p.position + correction[:3, 3]
    for pid in point_ids:
        if result.exists(L(pid)):
            slam_map.points[pid].position = np.asarray(result.atPoint3(L(pid)))
    removed = _remove_outliers(slam_map, edges, camera, scale_factor, pixel_sigma)
    return {
        "keyframes": len(window_set),
        "fixed": len(fixed),
        "points": len(point_ids),
        "edges": len(edges),
        "iterations": optimizer.iterations(),  # 0: LM found no step that lowers the error (map unchanged)
        "removed": removed,
    }


def _remove_outliers(slam_map: Map, edges: list, camera: PinholeCamera, scale_factor: float, pixel_sigma: float) -> int:
    """Drop observations whose chi-square after the optimisation exceeds ORB-SLAM's thresholds."""
    if not edges:
        return 0
    pid, k, i, stereo, octave, u_obs, v_obs, depth = (np.array(c) for c in zip(*edges, strict=True))
    keyframes = np.unique(k)
    T_cw = np.array([np.linalg.inv(slam_map.keyframes[int(kk)].T_wc) for kk in keyframes])
    which = np.searchsorted(keyframes, k)
    R, t = T_cw[which, :3, :3], T_cw[which, :3, 3]
    pts = slam_map.points
    P = np.array([pts[p].position if p in pts else np.zeros(3) for p in pid.tolist()])
    pc = np.einsum("nij,nj->ni", R, P) + t
    z = np.where(pc[:, 2] > 1e-6, pc[:, 2], np.nan)
    uv = np.stack([u_obs, v_obs], 1)
    depth = depth.astype(np.float32)  # the keypoints' own precision (bf / depth as before)
    u = camera.fx * pc[:, 0] / z + camera.cx
    v = camera.fy * pc[:, 1] / z + camera.cy
    r2 = (u - uv[:, 0]) ** 2 + (v - uv[:, 1]) ** 2
    with np.errstate(divide="ignore", invalid="ignore"):
        r2 = r2 + np.where(stereo, ((u - camera.bf / z) - (uv[:, 0] - camera.bf / depth)) ** 2, 0.0)
    chi2 = r2 / (pixel_sigma * scale_factor ** octave.astype(float)) ** 2
    bad = ~(chi2 <= np.where(stereo, CHI2_STEREO, CHI2_MONO))
    removed = 0
    for p_, k_, i_ in zip(pid[bad], k[bad], i[bad], strict=True):
        p = slam_map.points.get(int(p_))
        if p is None:
            continue
        p.observations.pop(int(k_), None)
        kf = slam_map.keyframes[int(k_)]
        if kf.point_ids[i_] == p_:
            kf.point_ids[i_] = -1
        removed += 1
        if not p.observations:
            slam_map.erase_point(int(p_))
    return removed
