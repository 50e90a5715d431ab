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

In three steps, so that the solve needs no map and runs in a worker process as well (``slam.ba.worker``):
:func:`build_problem` (map -> arrays), :func:`solve` (arrays -> arrays, GTSAM), :func:`apply_result` (arrays ->
map).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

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


@dataclass
class BAProblem:
    """One bundle adjustment as plain arrays: what :func:`solve` needs, in this process or a worker's.

    Poses and points are in the order their GTSAM variables are created, edges in the order of their factors,
    so a problem solves to the same numbers wherever it runs."""

    kf_ids: np.ndarray  # (n,) keyframe ids of the pose variables
    fixed: np.ndarray  # (n,) bool: held by a stiff prior
    poses: np.ndarray  # (n, 4, 4) T_world_camera at build time
    point_ids: np.ndarray  # (m,) map point ids of the point variables
    positions: np.ndarray  # (m, 3) at build time
    edge_point: np.ndarray  # (e,) row in point_ids
    edge_kf: np.ndarray  # (e,) row in kf_ids
    edge_kp: np.ndarray  # (e,) keypoint index in that keyframe
    edge_uvz: np.ndarray  # (e, 3) the keypoint's u, v and depth (0: none)
    edge_octave: np.ndarray  # (e,)
    camera: tuple[float, float, float, float, float, float]  # fx, fy, cx, cy, baseline, bf
    scale_factor: float
    pixel_sigma: float
    iterations: int


@dataclass
class BAResult:
    status: str  # ok | failed (indeterminate system) | rejected (a keyframe jumped: divergence)
    poses: np.ndarray | None = None  # (n, 4, 4), fixed ones unchanged
    positions: np.ndarray | None = None  # (m, 3)
    outliers: np.ndarray | None = None  # (e,) bool: chi-square above ORB-SLAM's threshold afterwards
    iterations: int = 0  # 0: LM found no step that lowers the error (map unchanged)


def build_problem(
    slam_map: Map,
    window: list[int],
    camera: PinholeCamera,
    scale_factor: float,
    pixel_sigma: float = 1.0,
    iterations: int = 8,
) -> BAProblem | None:
    """The window's bundle adjustment as a :class:`BAProblem` (None: nothing to optimise)."""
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
        return None
    if not fixed:
        fixed = {min(window_set)}
        window_set.discard(min(window_set))
    kf_ids = list(window_set | fixed)
    row = {k: r for r, k in enumerate(kf_ids)}
    kps = [slam_map.keyframes[k].features for k in kf_ids]
    kept, e_point, e_kf, e_kp = [], [], [], []
    for pid in point_ids:
        obs = [(row[k], i) for k, i in slam_map.points[pid].observations.items() if k in row]
        if not obs:
            continue
        for r, i in obs:
            e_point.append(len(kept))
            e_kf.append(r)
            e_kp.append(i)
        kept.append(pid)
    if not e_point:
        return None
    e_kf_arr, e_kp_arr = np.array(e_kf, int), np.array(e_kp, int)
    uvz = np.zeros((len(e_kf), 3))
    octave = np.zeros(len(e_kf), int)
    for r, f in enumerate(kps):  # gathered per keyframe: the keypoints' own float32 values, widened exactly
        sel = e_kf_arr == r
        idx = e_kp_arr[sel]
        uvz[sel, :2] = f.uv[idx]
        uvz[sel, 2] = f.depth[idx]
        octave[sel] = f.octave[idx]
    return BAProblem(
        kf_ids=np.array(kf_ids, int),
        fixed=np.array([k in fixed for k in kf_ids]),
        poses=np.array([slam_map.keyframes[k].T_wc for k in kf_ids]),
        point_ids=np.array(kept, int),
        positions=np.array([slam_map.points[p].position for p in kept]).reshape(-1, 3),
        edge_point=np.array(e_point, int),
        edge_kf=e_kf_arr,
        edge_kp=e_kp_arr,
        edge_uvz=uvz,
        edge_octave=octave,
        camera=(camera.fx, camera.fy, camera.cx, camera.cy, camera.baseline, camera.bf),
        scale_factor=scale_factor,
        pixel_sigma=pixel_sigma,
        iterations=iterations,
    )


def solve(problem: BAProblem, factors: FactorCache | None = None) -> BAResult:
    """Levenberg-Marquardt on the problem's factor graph, then the chi-square of every edge (touches no map:
    it runs in a worker process as well, ``slam.ba.worker: process``). ``factors``: the projection factors of
    earlier problems of the same map, reused (one SLAM's cache: point and keyframe ids are its own)."""
    fx, fy, cx, cy, baseline, bf = problem.camera
    graph, values = gtsam.NonlinearFactorGraph(), gtsam.Values()
    kf_ids = problem.kf_ids.tolist()
    for k, T, is_fixed in zip(kf_ids, problem.poses, problem.fixed.tolist(), strict=True):
        pose = gtsam.Pose3(T)
        values.insert(X(k), pose)
        if is_fixed:
            graph.add(gtsam.PriorFactorPose3(X(k), pose, FIXED_POSE_NOISE))
    factors = factors if factors is not None else FactorCache()
    l_keys = [L(pid) for pid in problem.point_ids.tolist()]
    for key, position in zip(l_keys, problem.positions, strict=True):  # GTSAM's variable order: poses, then points
        values.insert(key, gtsam.Point3(position))
    for factor in factors.of(problem):
        graph.add(factor)
    params = gtsam.LevenbergMarquardtParams()
    params.setMaxIterations(problem.iterations)
    try:
        optimizer = gtsam.LevenbergMarquardtOptimizer(graph, values, params)
        result = optimizer.optimize()
    except RuntimeError:  # an indeterminate system (e.g. a point seen once, far away): keep the map as it was
        return BAResult("failed")
    poses = problem.poses.copy()
    for r, k in enumerate(kf_ids):
        if problem.fixed[r]:
            continue
        poses[r] = result.atPose3(X(k)).matrix()
        d = np.linalg.inv(problem.poses[r]) @ poses[r]  # a jump this large is a failed optimisation: keep the map
        if np.linalg.norm(d[:3, 3]) > MAX_STEP_M or rotation_angle(d[:3, :3]) > np.radians(MAX_STEP_DEG):
            return BAResult("rejected")
    positions = np.array([np.asarray(result.atPoint3(key)) for key in l_keys]).reshape(-1, 3)
    outliers = _outliers(problem, poses, positions, bf)
    return BAResult("ok", poses, positions, outliers, optimizer.iterations())


class FactorCache:
    """The projection factors of one SLAM's bundle adjustments by (point, keyframe, keypoint): an edge's factor
    depends on nothing else (its measurement is the keypoint's, its noise the keypoint's octave), and consecutive
    local windows share most edges, so each is made once (GTSAM factors are immutable; a graph holds them by
    reference). Entries no problem used lately are dropped."""

    def __init__(self):
        self._factors: dict[tuple[int, int, int], object] = {}
        self._used: set[tuple[int, int, int]] = set()
        self._tag: tuple | None = None

    def start(self, problem: BAProblem) -> None:
        tag = (problem.camera, problem.pixel_sigma, problem.scale_factor)
        if tag != self._tag:  # another camera or noise: nothing made before applies
            fx, fy, cx, cy, baseline, _ = problem.camera
            self._factors, self._tag, self._noise = {}, tag, {}
            self._K_stereo = gtsam.Cal3_S2Stereo(fx, fy, 0.0, cx, cy, baseline)
            self._K_mono = gtsam.Cal3_S2(fx, fy, 0.0, cx, cy)
        self._used = set()

    def of(self, problem: BAProblem) -> list:
        """The factors of the problem's edges, in edge order (made where not cached)."""
        self.start(problem)
        pids = problem.point_ids[problem.edge_point].tolist()
        kfs = problem.kf_ids[problem.edge_kf].tolist()
        keys = list(zip(pids, kfs, problem.edge_kp.tolist(), strict=True))
        cache = self._factors
        for e, key in enumerate(keys):
            if key not in cache:
                cache[key] = self._make(problem, e, key[0], key[1])
        self._used = set(keys)
        out = [cache[key] for key in keys]
        self.finish()
        return out

    def _make(self, problem: BAProblem, e: int, pid: int, kf: int):
        u, v, z = (float(c) for c in problem.edge_uvz[e])
        octave = int(problem.edge_octave[e])
        stereo = z > 0
        noise_key = (octave, 3 if stereo else 2)
        noise = self._noise.get(noise_key)
        if noise is None:
            sigma = problem.pixel_sigma * problem.scale_factor**octave
            noise = self._noise[noise_key] = _noise(noise_key[1], sigma, HUBER_STEREO if stereo else HUBER_MONO)
        if stereo:
            bf = problem.camera[5]
            return gtsam.GenericStereoFactor3D(
                gtsam.StereoPoint2(u, u - bf / z, v), noise, X(kf), L(pid), self._K_stereo
            )
        return gtsam.GenericProjectionFactorCal3_S2(gtsam.Point2(u, v), noise, X(kf), L(pid), self._K_mono)

    def finish(self) -> None:
        if len(self._factors) > 3 * len(self._used):  # bounded: keep what the last problem used
            self._factors = {k: self._factors[k] for k in self._used}

    def __len__(self) -> int:
        return len(self._factors)


def _outliers(problem: BAProblem, poses: np.ndarray, positions: np.ndarray, bf: float) -> np.ndarray:
    """Edges whose chi-square after the optimisation exceeds ORB-SLAM's thresholds."""
    fx, fy, cx, cy, _, _ = problem.camera
    T_cw = np.array([np.linalg.inv(T) for T in poses])[problem.edge_kf]
    R, t = T_cw[:, :3, :3], T_cw[:, :3, 3]
    pc = np.einsum("nij,nj->ni", R, positions[problem.edge_point]) + t
    z = np.where(pc[:, 2] > 1e-6, pc[:, 2], np.nan)
    u_obs, v_obs = problem.edge_uvz[:, 0], problem.edge_uvz[:, 1]
    depth = problem.edge_uvz[:, 2].astype(np.float32)  # the keypoints' own precision (bf / depth as before)
    stereo = problem.edge_uvz[:, 2] > 0
    u = fx * pc[:, 0] / z + cx
    v = fy * pc[:, 1] / z + cy
    r2 = (u - u_obs) ** 2 + (v - v_obs) ** 2
    with np.errstate(divide="ignore", invalid="ignore"):
        r2 = r2 + np.where(stereo, ((u - bf / z) - (u_obs - bf / depth)) ** 2, 0.0)
    chi2 = r2 / (problem.pixel_sigma * problem.scale_factor ** problem.edge_octave.astype(float)) ** 2
    return ~(chi2 <= np.where(stereo, CHI2_STEREO, CHI2_MONO))


def apply_result(slam_map: Map, problem: BAProblem, result: BAResult) -> dict:
    """Write a solved problem into the map: the optimised poses and points, points seen by one keyframe moved
    with it, outlier observations removed. Keyframes and points the map dropped since the problem was built
    (culled while a worker solved it) are skipped. Returns statistics."""
    if result.status != "ok":
        return {"keyframes": 0, "points": 0, "removed": 0, result.status: True}
    optimised = set(problem.point_ids.tolist())
    moved = 0
    for r, k in enumerate(problem.kf_ids.tolist()):
        kf = slam_map.keyframes.get(k)
        if problem.fixed[r] or kf is None:
            continue
        new = result.poses[r]
        correction = new @ np.linalg.inv(kf.T_wc)
        kf.T_wc = new.copy()
        moved += 1
        R, t = correction[:3, :3], correction[:3, 3]
        for pid in kf.point_ids[kf.point_ids >= 0].tolist():  # points left out (seen by this keyframe only) move
            p = slam_map.points.get(pid)
            if p is not None and pid not in optimised and p.ref_kf == k:
                p.position = R @ p.position + t
    for pid, position in zip(problem.point_ids.tolist(), result.positions, strict=True):
        p = slam_map.points.get(pid)
        if p is not None:
            p.position = position.copy()
    removed = 0
    bad = np.flatnonzero(result.outliers)
    bad_points, bad_kfs = problem.point_ids[problem.edge_point[bad]], problem.kf_ids[problem.edge_kf[bad]]
    for p_, k_, i_ in zip(bad_points, bad_kfs, problem.edge_kp[bad], strict=True):
        p = slam_map.points.get(int(p_))
        if p is None or p.observations.pop(int(k_), None) is None:
            continue
        slam_map.touched.add(p.id)
        kf = slam_map.keyframes.get(int(k_))
        if kf is not None and kf.point_ids[i_] == p_:
            kf.point_ids[i_] = -1
        removed += 1
        if not p.observations:
            slam_map.erase_point(int(p_))
    return {
        "keyframes": moved,
        "fixed": int(problem.fixed.sum()),
        "points": len(problem.point_ids),
        "edges": len(problem.edge_point),
        "iterations": result.iterations,
        "removed": removed,
    }
