"""``NavSLAM``: the online SLAM (tracking, keyframes + local BA, loop closing, navigation map).

States (as ORB-SLAM's):

* ``NOT_INITIALIZED`` until a frame has ``init_min_features`` keypoints with valid depth; that frame
  becomes the first keyframe at ``T_world_camera0``;
* ``OK`` when the refined pose has at least ``min_inliers`` inlier matches to the map;
* ``RECENTLY_LOST`` for the first ``lost_after - 1`` consecutive frames below that (the reported pose
  is the constant-velocity prediction);
* ``LOST`` from the ``lost_after``-th such frame on, until a relocalisation against the keyframes
  succeeds (``relocalization_inliers`` PnP inliers). A LOST frame is what the paper calls a
  *tracking failure*.

The pose is never NaN: a frame whose estimate is not finite counts as failed.
"""

from __future__ import annotations

import dataclasses
import time
from collections import defaultdict
from dataclasses import dataclass, field
from enum import Enum

import cv2
import numpy as np

from toolkit.errors import SafeNavError
from toolkit.se3 import inv, orthonormalize, rotation_angle, transform
from toolkit.slam.bundle_adjustment import BAProblem, FactorCache, apply_result, build_problem, solve
from toolkit.slam.camera import PinholeCamera
from toolkit.slam.config import SlamConfig
from toolkit.slam.features import Features, ORBExtractor
from toolkit.slam.map import KeyFrame, Map, MapPoint
from toolkit.slam.matching import match_ratio, rotation_consistent, search_by_projection
from toolkit.slam.pose import observations, pnp_ransac_colmap, pnp_ransac_opencv, refine_pose

SATURATION = 1.001  # readings within 0.1 % of min_depth are the sensor's saturated minimum


class TrackingState(str, Enum):
    NOT_INITIALIZED = "NOT_INITIALIZED"
    OK = "OK"
    RECENTLY_LOST = "RECENTLY_LOST"
    LOST = "LOST"


class SlamInputError(SafeNavError):
    """A frame the SLAM cannot take (wrong size or type, timestamps out of order)."""


@dataclass
class PreparedFrame:
    """:meth:`NavSLAM.prepare`'s output: a checked frame's depth (m) and ORB features."""

    timestamp: float
    depth: np.ndarray
    features: Features
    seconds: float  # spent preparing it


CULL_AGE = 3  # keyframes after its own by which a map point must be seen by a second keyframe (ORB-SLAM's)


def fails_culling(p: MapPoint, kf_id: int) -> bool:
    """ORB-SLAM's map point culling test at keyframe ``kf_id``: found in under a quarter of the frames it fell in
    view of, or still seen by one keyframe ``CULL_AGE`` keyframes after its own."""
    return (p.n_visible > 4 and p.found_ratio < 0.25) or (kf_id - p.ref_kf >= CULL_AGE and len(p.observations) < 2)


@dataclass
class TrackResult:
    state: TrackingState
    T_world_camera: np.ndarray
    n_features: int
    n_inliers: int
    timestamp: float
    is_keyframe: bool = False
    loop_closed: bool = False
    features: Features | None = None

    @property
    def ok(self) -> bool:
        return self.state == TrackingState.OK


@dataclass
class FrameRecord:
    timestamp: float
    state: TrackingState
    T_wc: np.ndarray
    n_features: int
    n_inliers: int
    keyframe: int  # reference keyframe id (pose is re-expressed relative to it after loop closure)
    T_ref_c: np.ndarray = field(default_factory=lambda: np.eye(4))
    map_id: int = 0  # the map the frame was tracked in (a new one starts after a loss, see new_map_after)


class NavSLAM:
    """RGB-D SLAM; call :meth:`track` once per frame, in time order."""

    def __init__(
        self,
        camera: PinholeCamera,
        config: SlamConfig | None = None,
        T_world_camera0: np.ndarray | None = None,
        vocabulary=None,
    ):
        self.cfg = config or SlamConfig()
        self.camera = dataclasses.replace(camera, baseline=self.cfg.tracking.virtual_baseline)
        o = self.cfg.orb
        self.extractor = ORBExtractor.from_config(o)
        self.T0 = np.eye(4) if T_world_camera0 is None else np.asarray(T_world_camera0, float)
        self.map = Map()
        self.state = TrackingState.NOT_INITIALIZED
        self.frames: list[FrameRecord] = []
        self.timings: dict[str, float] = defaultdict(float)
        self.frame_seconds: list[float] = []  # each track() call's time (per-frame cost against map size)
        self.loop_closures = 0
        self.culled_keyframes = 0
        self.map_id, self.maps_started, self.maps_merged = 0, 1, 0
        self._lost_trackable = 0  # LOST frames in a row that had a view to start a new map on
        self.ba_runs, self.ba_stalled = 0, 0  # local BAs, and those that left the window unchanged
        self.ba_deferred = 0  # async: keyframes whose adjustment waited for the worker (joined to a later window)
        self._T_last = self.T0.copy()
        self._velocity: np.ndarray | None = None
        self._odom: np.ndarray | None = None  # motion prior accumulated since the last tracked pose
        self._ref_kf: int | None = None
        self._fails = 0
        self._frames_since_kf = 0
        self._last_t: float | None = None
        self._tracked_kps: dict[int, int] = {}
        self._last_frame: tuple[Features, np.ndarray] | None = None  # last tracked non-keyframe: VO points
        self._map_epoch = 0  # bumped whenever keyframe processing may have changed map points
        self._local_cache: tuple | None = None
        self._ref_points: tuple | None = None  # (key, positions) of the reference keyframe's map points
        self._peak_inliers = 0
        from toolkit.slam.loop_closing import LoopCloser
        from toolkit.slam.navmap import NavMap

        self.loop_closer = LoopCloser(self, vocabulary) if self.cfg.loop.enabled else None
        self._ba_process = None
        self._factors = FactorCache()  # inline: the projection factors made for earlier adjustments
        self._ba_pending: list[tuple[BAProblem, str]] = []  # sent to the worker, not yet written in: (problem, kind)
        self._keyframes_since_ba = 0  # keyframes made since the last local bundle adjustment (``ba.every``)
        self._ba_async = self.cfg.ba.worker == "async"
        self._ba_deferred: list[int] = []  # async: keyframes made while the worker was busy, adjusted when it is free
        if self.cfg.ba.worker in ("process", "async"):
            from toolkit.slam.ba_worker import BAProcess

            self._ba_process = BAProcess()
        self.navmap = None
        if self.cfg.navmap.enabled and self.cfg.navmap.worker == "process":
            from toolkit.slam.navmap_worker import NavMapProcess

            self.navmap = NavMapProcess(self.cfg.navmap, self.T0)
        elif self.cfg.navmap.enabled:
            self.navmap = NavMap(self.cfg.navmap, self.T0)

    # ---- input -------------------------------------------------------------------------------------
    def prepare(self, rgb: np.ndarray, depth: np.ndarray, t: float) -> PreparedFrame:
        """A frame's checks, conversions and ORB features: everything of :meth:`track` that does not depend on
        the SLAM's state, so a reader thread can do it for the next frame while this one is tracked (OpenCV
        releases the GIL; ``safenav slam`` does so). Pass the result to :meth:`track` as ``prepared``."""
        t0 = time.perf_counter()
        gray, d = self._check(rgb, depth, t)
        feats = self.extractor.detect(gray, d)
        return PreparedFrame(t, d, feats, time.perf_counter() - t0)

    def _check(self, rgb: np.ndarray, depth: np.ndarray, t: float) -> tuple[np.ndarray, np.ndarray]:
        cam = self.camera
        if not isinstance(rgb, np.ndarray) or rgb.ndim not in (2, 3) or (rgb.ndim == 3 and rgb.shape[2] not in (3, 4)):
            raise SlamInputError(f"rgb must be an HxWx3 (or HxW) array, got {getattr(rgb, 'shape', type(rgb))}")
        if rgb.shape[:2] != (cam.height, cam.width):
            raise SlamInputError(f"rgb is {rgb.shape[1]}x{rgb.shape[0]} but the camera is {cam.width}x{cam.height}")
        if not isinstance(depth, np.ndarray) or depth.shape != rgb.shape[:2]:
            raise SlamInputError(
                f"depth must be an HxW array of the rgb's size {rgb.shape[1]}x{rgb.shape[0]}, got "
                f"{getattr(depth, 'shape', type(depth))}"
            )
        if not np.isfinite(t):
            raise SlamInputError(f"timestamp {t} is not a finite number")
        if rgb.dtype != np.uint8:
            rgb = np.clip(rgb, 0, 255).astype(np.uint8)
        gray = rgb if rgb.ndim == 2 else cv2.cvtColor(rgb[..., :3], cv2.COLOR_RGB2GRAY)
        d = (
            depth.astype(np.float32) / cam.depth_scale
            if np.issubdtype(depth.dtype, np.integer)
            else depth.astype(np.float32)
        )
        tc = self.cfg.tracking
        # a reading at min_depth is a saturated one (the simulated sensor, like habitat-lab's, reads a nearer
        # surface as its minimum range), not a range: invalid as well
        valid = np.isfinite(d) & (d > tc.min_depth * SATURATION) & (d <= tc.max_depth)
        d = np.where(valid, d, 0.0).astype(np.float32)
        return gray, d

    # ---- the main entry point ------------------------------------------------------------------------
    def track(
        self,
        rgb: np.ndarray,
        depth: np.ndarray,
        t: float,
        T_prior: np.ndarray | None = None,
        prepared: PreparedFrame | None = None,
    ) -> TrackResult:
        """Track one RGB-D frame (depth in metres as float, or raw 16-bit scaled by ``depth_scale``).

        ``T_prior``, when given, is the camera's motion since the previous frame (``T_prev_cur``, e.g. from
        wheel odometry or the commanded velocities): it replaces the constant-velocity model's prediction,
        which is off by a whole turn whenever the robot's action changes (and unknown on the first frame
        after initialisation). ``prepared``: this frame's :meth:`prepare`, done beforehand (its time counts
        as ``orb``)."""
        t0 = time.perf_counter()
        if self._last_t is not None and t <= self._last_t:
            raise SlamInputError(
                f"timestamp {t} is not after the previous frame's {self._last_t}: frames must come in time order"
            )
        if T_prior is None:
            self._odom = None
        else:
            self._odom = (self._odom if self._odom is not None else np.eye(4)) @ T_prior
        if prepared is None:
            prepared = self.prepare(rgb, depth, t)
        elif prepared.timestamp != t:
            raise SlamInputError(f"the prepared frame is of time {prepared.timestamp}, not {t}")
        self._last_t = t
        d, feats = prepared.depth, prepared.features
        self.timings["orb"] += prepared.seconds
        is_kf, loop = False, False
        if self._ba_async and (self._ba_pending or self._ba_deferred):
            self._poll_mapping()
        if self.state == TrackingState.NOT_INITIALIZED:
            # anchored where this frame is: the start pose moved by the motion prior since frame 0 (a map that
            # initialises at frame k > 0 must not put frame k at frame 0's pose)
            T_here = self.T0 @ self._odom if self._odom is not None else self.T0.copy()
            if int((feats.depth > 0).sum()) >= self.cfg.tracking.init_min_features:
                self._create_keyframe(feats, d, T_here, {}, t)
                self.state, inliers, T_wc, is_kf = TrackingState.OK, int((feats.depth > 0).sum()), T_here.copy(), True
                self._T_last, self._odom = T_here.copy(), None
            else:
                inliers, T_wc = 0, T_here.copy()
        else:
            T_wc, inliers, matches = self._track_frame(feats)
            self._tracked_kps = matches
            self._last_frame = None
            if self.state == TrackingState.OK:
                self._velocity = orthonormalize(inv(self._T_last) @ T_wc)
                self._T_last = T_wc
                self._odom = None
                self._frames_since_kf += 1
                self._last_frame = (feats, T_wc.copy())
                if self._need_keyframe(inliers, len(matches), feats, T_wc):
                    self._last_frame = None  # its points are in the map now
                    t1 = time.perf_counter()
                    if self._ba_pending and not self._ba_async:  # tracked against the map before the adjustment
                        self.sync_mapping()
                        T_wc = self._T_last = self._refit(T_wc, matches, feats)
                    kf = self._create_keyframe(feats, d, T_wc, matches, t)
                    is_kf = True
                    loop = self._after_keyframe(kf)
                    self._map_epoch += 1
                    self._tick("keyframe", t1)
                    T_wc = self.map.keyframes[kf.id].T_wc.copy() if not loop else T_wc
                    self._T_last = self.map.keyframes[kf.id].T_wc.copy()
            else:
                T_wc = self._prediction()  # _odom keeps the motion since the last tracked pose
                tc = self.cfg.tracking
                if tc.bridge_with_prior and self._odom is not None and self.state == TrackingState.RECENTLY_LOST:
                    # at 2 Hz a 12 deg turn can swap the view for surfaces no keyframe has mapped; with odometry
                    # the prediction is good for a step or two, so the next frame can track on this one's points
                    self._last_frame = (feats, T_wc.copy())
                trackable = int((feats.depth > 0).sum()) >= tc.init_min_features
                self._lost_trackable = self._lost_trackable + 1 if self.state == TrackingState.LOST and trackable else 0
                if tc.new_map_after and self._lost_trackable >= tc.new_map_after:
                    t1 = time.perf_counter()
                    T_wc, inliers = self._start_new_map(feats, d, T_wc, t)
                    is_kf = True
                    self._tick("keyframe", t1)
        ref = self._ref_kf if self._ref_kf is not None else -1
        T_ref_c = inv(self.map.keyframes[ref].T_wc) @ T_wc if ref >= 0 else np.eye(4)
        self.frames.append(FrameRecord(t, self.state, T_wc.copy(), len(feats), inliers, ref, T_ref_c, self.map_id))
        self._tick("total", t0)
        self.frame_seconds.append(time.perf_counter() - t0)
        return TrackResult(self.state, T_wc.copy(), len(feats), inliers, t, is_kf, loop, feats)

    def _start_new_map(
        self, feats: Features, depth: np.ndarray, T_here: np.ndarray, t: float
    ) -> tuple[np.ndarray, int]:
        """ORB-SLAM3's Atlas behaviour after a loss that relocalisation cannot end: a new map starts at this
        frame, placed at the predicted pose (the last tracked pose moved by the motion prior, or by the
        constant-velocity model without one), its first keyframe unconnected to the old map. Tracking goes
        on in it; a loop closure that links it to an older map merges the two (:mod:`loop_closing`)."""
        self.map_id = max(kf.map_id for kf in self.map.keyframes.values()) + 1 if self.map.keyframes else 0
        self.maps_started += 1
        self.sync_mapping()
        kf = self._create_keyframe(feats, depth, T_here, {}, t)  # in the new map (self.map_id)
        self.state, self._fails, self._lost_trackable = TrackingState.OK, 0, 0
        self._T_last, self._odom, self._velocity, self._last_frame = T_here.copy(), None, None, None
        loop = self._after_keyframe(kf)
        self._map_epoch += 1
        T_wc = self.map.keyframes[kf.id].T_wc.copy() if kf.id in self.map.keyframes else T_here
        if loop:
            self._T_last = T_wc.copy()
        return T_wc, int((feats.depth > 0).sum())

    def _tick(self, key: str, t0: float) -> None:
        self.timings[key] += time.perf_counter() - t0

    # ---- tracking ----------------------------------------------------------------------------------------
    def _local_map(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The points of the reference keyframe's covisible neighbourhood: ids, positions, descriptors.
        Cached until the map changes (a keyframe, with its local mapping and loop closing) or the
        reference keyframe does: most frames track against the same local map as the one before."""
        key = (self._ref_kf, self._map_epoch)
        if self._local_cache is None or self._local_cache[0] != key:
            kfs = self.map.local_keyframes(self._ref_kf, self.cfg.tracking.local_keyframes)
            ids = np.array(self.map.points_of(kfs), int)
            pts = self.map.points
            angles = np.array([pts[i].angle for i in ids], np.float32)
            if len(ids) == 0:
                local = ids, np.zeros((0, 3)), np.zeros((0, 32), np.uint8)
            else:
                local = ids, np.array([pts[i].position for i in ids]), np.array([pts[i].descriptor for i in ids])
            self._local_cache = (key, local, angles)
        _, local, self._local_angles = self._local_cache
        return local

    def _last_frame_points(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """ORB-SLAM2's RGB-D "visual odometry" points: the last tracked frame's keypoints that have depth but no
        map point, back-projected at its pose. Matched beside the local map, they carry tracking through a
        turn into a part of the room that no keyframe has mapped yet; they never enter the map."""
        if self._last_frame is None or not self.cfg.tracking.vo_points:
            return np.zeros((0, 3)), np.zeros((0, 32), np.uint8), np.zeros(0, np.float32)
        f, T_wc = self._last_frame
        free = (f.depth > 0) & ~np.isin(np.arange(len(f)), list(self._tracked_kps))
        P = transform(T_wc, self.camera.backproject(f.uv[free], f.depth[free]))
        angles = f.angle[free] if f.angle is not None else np.zeros(int(free.sum()), np.float32)
        return P, f.desc[free], angles.astype(np.float32)

    def _consistent(self, pairs: np.ndarray, angles: np.ndarray, feats: Features) -> np.ndarray:
        """Keep (point row, keypoint) pairs passing the orientation-histogram check."""
        if len(pairs) == 0 or feats.angle is None:
            return pairs
        return pairs[rotation_consistent(angles[pairs[:, 0]], feats.angle[pairs[:, 1]])]

    def _project(self, T_wc: np.ndarray, P: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        pc = transform(inv(T_wc), P)
        cam = self.camera
        z = pc[:, 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            uv = np.stack([cam.fx * pc[:, 0] / z + cam.cx, cam.fy * pc[:, 1] / z + cam.cy], 1)
        visible = (z > 0.05) & (uv[:, 0] >= 0) & (uv[:, 0] < cam.width) & (uv[:, 1] >= 0) & (uv[:, 1] < cam.height)
        return uv, visible

    def _refine(self, T_wc: np.ndarray, pairs: np.ndarray, P: np.ndarray, feats: Features):
        """pairs: (point row, keypoint) -> (T_wc, inlier pairs)."""
        if len(pairs) < 6:
            return T_wc, pairs[:0]
        obs = observations(
            P[pairs[:, 0]],
            feats.uv[pairs[:, 1]],
            feats.depth[pairs[:, 1]],
            feats.octave[pairs[:, 1]],
            self.camera,
            self.cfg.orb.scale_factor,
        )
        T_cw, inl = refine_pose(inv(T_wc), obs, self.camera)
        if not np.all(np.isfinite(T_cw)):
            return T_wc, pairs[:0]
        return inv(T_cw), pairs[inl]

    def _refit(self, T_wc: np.ndarray, matches: dict[int, int], feats: Features) -> np.ndarray:
        """The pose refined again on its map matches (keypoint -> point id) at their current positions: after a
        bundle adjustment from the worker was written in, before this frame becomes a keyframe (its new points
        and observations then sit where the adjusted map has them)."""
        kps = [k for k, pid in matches.items() if pid in self.map.points]
        if len(kps) < self.cfg.tracking.min_inliers:
            return T_wc
        P = np.array([self.map.points[matches[k]].position for k in kps])
        T, inliers = self._refine(T_wc, np.stack([np.arange(len(kps)), np.array(kps)], 1), P, feats)
        return T if len(inliers) >= self.cfg.tracking.min_inliers else T_wc

    def _pnp(self, points_w: np.ndarray, uv: np.ndarray):
        if self.cfg.tracking.pnp == "colmap":
            return pnp_ransac_colmap(points_w, uv, self.camera)
        return pnp_ransac_opencv(points_w, uv, self.camera)

    def _match_projection(self, T_wc, P, D, feats, radius, exclude=None) -> np.ndarray:
        uv, vis = self._project(T_wc, P)
        rows = np.flatnonzero(vis)
        if exclude is not None:
            rows = rows[~np.isin(rows, exclude)]
        if len(rows) == 0:
            return np.zeros((0, 2), int)
        m = search_by_projection(uv[rows], D[rows], np.full(len(rows), radius), feats.uv, feats.desc)
        m[:, 0] = rows[m[:, 0]]
        return self._consistent(m, self._local_angles, feats)

    def _track_frame(self, feats: Features) -> tuple[np.ndarray, int, dict[int, int]]:
        tc = self.cfg.tracking
        t0 = time.perf_counter()
        ids, P, D = self._local_map()
        P_vo, D_vo, a_vo = self._last_frame_points()
        if len(P_vo):  # VO points get id -1: they help the pose, never the map's statistics
            ids, P, D = np.r_[ids, np.full(len(P_vo), -1)], np.r_[P, P_vo], np.r_[D, D_vo]
            self._local_angles = np.r_[self._local_angles, a_vo]
        T_pred = self._prediction()
        best_T, best = T_pred, np.zeros((0, 2), int)
        if len(ids) and len(feats):
            candidates = []
            for radius in (tc.motion_radius_px, 2 * tc.motion_radius_px):  # ORB-SLAM widens the search once
                pairs = self._match_projection(T_pred, P, D, feats, radius)
                candidates.append(self._refine(T_pred, pairs, P, feats))
                if len(candidates[-1][1]) >= tc.min_inliers:
                    break
            plausible = [len(c[1]) for c in candidates if self._plausible(T_pred, c[0])]
            if max(plausible, default=0) < 2 * tc.min_inliers:
                # the motion model may have failed (e.g. the action changed): also match by descriptor
                m = self._consistent(
                    match_ratio(feats.desc, D, ratio=tc.match_ratio)[:, ::-1], self._local_angles, feats
                )[:, ::-1]
                T_cw, mask = self._pnp(P[m[:, 1]], feats.uv[m[:, 0]]) if len(m) >= 6 else (None, None)
                if T_cw is not None:
                    candidates.append(self._refine(inv(T_cw), m[mask][:, ::-1], P, feats))
            # judge every candidate by tracking the whole local map around it: a pose locked one texture
            # period off explains its own matches but far fewer of the map's points than the true pose
            for T_c, inl_c in candidates:
                if len(inl_c) < tc.min_inliers // 2 or not self._plausible(T_pred, T_c):
                    continue
                more = self._match_projection(T_c, P, D, feats, tc.local_radius_px)
                T3, inl3 = self._refine(T_c, more, P, feats)
                if len(inl3) < len(inl_c) or not self._plausible(T_pred, T3):
                    T3, inl3 = T_c, inl_c
                if len(inl3) > len(best):
                    best_T, best = T3, inl3
            _, vis = self._project(best_T, P)
            seen = ids[vis & (ids >= 0)].tolist()
            for i in seen:
                self.map.points[i].n_visible += 1
            for i in ids[best[:, 0]]:
                if i >= 0:
                    self.map.points[int(i)].n_found += 1
            self.map.touched.update(seen)  # only a point in view can fail the found-ratio test anew
        self._tick("track", t0)
        inliers = len(best)
        if inliers >= tc.min_inliers and np.all(np.isfinite(best_T)) and self._plausible(T_pred, best_T):
            self.state, self._fails = TrackingState.OK, 0
            return best_T, inliers, {int(k): int(ids[p]) for p, k in best if ids[p] >= 0}
        self._fails += 1
        self.state = TrackingState.RECENTLY_LOST if self._fails < tc.lost_after else TrackingState.LOST
        if self.state == TrackingState.LOST:
            reloc = self._relocalize(feats)
            if reloc is not None:
                return reloc
        return T_pred, inliers, {}

    def _prediction(self) -> np.ndarray:
        """The pose this frame is predicted at: the last tracked pose moved by the motion prior since then,
        or by the constant-velocity model (ORB-SLAM's) without one."""
        if self._odom is not None:
            return self._T_last @ self._odom
        return self._T_last @ self._velocity if self._velocity is not None else self._T_last

    def _plausible(self, T_pred: np.ndarray, T_wc: np.ndarray) -> bool:
        """Reject an estimate that jumps away from both the motion model and the last pose (a repeated
        texture can make PnP lock on a pose shifted by one texture period, with many consistent inliers).
        The last pose counts too: when the action changes (a left turn after a right one) the constant-
        velocity prediction is off by twice the turn, while the true pose is one step from the last."""
        if self._velocity is None:
            return True
        tc = self.cfg.tracking
        for T_ref in (T_pred, self._T_last):
            d = inv(T_ref) @ T_wc
            if np.linalg.norm(d[:3, 3]) <= tc.max_jump_m and rotation_angle(d[:3, :3]) <= np.radians(tc.max_jump_deg):
                return True
        return False

    def _relocalize(self, feats: Features):
        tc = self.cfg.tracking
        if len(feats) < tc.relocalization_inliers:
            return None
        candidates = self.loop_closer.candidates(feats.desc, exclude=()) if self.loop_closer else []
        candidates += sorted(self.map.keyframes, reverse=True)[:10]
        for k in dict.fromkeys(candidates):
            kf = self.map.keyframes[k]
            ids = np.array([i for i in kf.point_ids if i >= 0 and i in self.map.points], int)
            if len(ids) < tc.relocalization_inliers:
                continue
            P = np.array([self.map.points[i].position for i in ids])
            D = np.array([self.map.points[i].descriptor for i in ids])
            angles = np.array([self.map.points[i].angle for i in ids], np.float32)
            m = self._consistent(match_ratio(feats.desc, D, ratio=tc.match_ratio)[:, ::-1], angles, feats)[:, ::-1]
            if len(m) < tc.relocalization_inliers:
                continue
            T_cw, mask = self._pnp(P[m[:, 1]], feats.uv[m[:, 0]])
            if T_cw is None:
                continue
            T_wc, inl = self._refine(inv(T_cw), m[mask][:, ::-1], P, feats)
            if len(inl) >= tc.relocalization_inliers:
                self.state, self._fails, self._ref_kf, self._velocity = TrackingState.OK, 0, k, None
                self.map_id = kf.map_id  # relocalised into that keyframe's map (an older one, after a new map)
                self._T_last = T_wc
                return T_wc, len(inl), {int(kp): int(ids[p]) for p, kp in inl}
        return None

    # ---- keyframes ------------------------------------------------------------------------------------------
    def _need_keyframe(self, inliers: int, map_inliers: int, feats: Features, T_wc: np.ndarray) -> bool:
        """``inliers``: all pose inliers; ``map_inliers``: those on map points (the rest are VO points)."""
        kc = self.cfg.keyframes
        if inliers < kc.min_tracked:
            return False
        if map_inliers < self.cfg.tracking.min_inliers:  # tracked by VO points alone: map this view now
            return True
        if kc.min_visible_ratio > 0 and self._ref_visible_share(T_wc) < kc.min_visible_ratio:
            return True
        # ORB-SLAM compares with the points the reference keyframe tracks; ours gain their later observations
        # only through keyframes, so we compare with the most inliers tracked since the last keyframe
        self._peak_inliers = max(self._peak_inliers, map_inliers)
        # ORB-SLAM2's RGB-D criterion: few close points tracked but many could be created
        close = (feats.depth > 0) & (feats.depth <= kc.close_depth)
        tracked_close = int(close[list(self._tracked_kps)].sum()) if self._tracked_kps else 0
        need_close = tracked_close < 100 and int(close.sum()) - tracked_close > 70
        return self._frames_since_kf >= kc.max_frames or map_inliers < kc.ref_ratio * self._peak_inliers or need_close

    def _ref_visible_share(self, T_wc: np.ndarray) -> float:
        """The share of the reference keyframe's map points that project into a frame at ``T_wc``."""
        key = (self._ref_kf, self._map_epoch)  # points move or vanish only when a keyframe is processed
        if self._ref_points is None or self._ref_points[0] != key:
            kf = self.map.keyframes.get(self._ref_kf)
            ids = [i for i in kf.point_ids if i >= 0 and i in self.map.points] if kf is not None else []
            self._ref_points = (key, np.array([self.map.points[i].position for i in ids]).reshape(-1, 3))
        P = self._ref_points[1]
        if not len(P):
            return 1.0
        _, vis = self._project(T_wc, P)
        return float(vis.mean())

    def _create_keyframe(
        self, feats: Features, depth: np.ndarray, T_wc: np.ndarray, matches: dict[int, int], t: float
    ) -> KeyFrame:
        kid = len(self.map.keyframes) and max(self.map.keyframes) + 1
        cloud = self.camera.depth_cloud(depth, self.cfg.navmap.pixel_stride)
        kf = KeyFrame(
            kid, len(self.frames), t, T_wc.copy(), feats, np.full(len(feats), -1, int), cloud, map_id=self.map_id
        )
        self.map.keyframes[kid] = kf
        for kp, pid in matches.items():
            if pid in self.map.points:
                self.map.add_observation(pid, kf, kp)
        kc = self.cfg.keyframes
        free = np.flatnonzero((kf.point_ids < 0) & (feats.depth > 0) & (feats.depth <= kc.max_point_depth))
        free = free[np.argsort(feats.depth[free], kind="stable")][: kc.max_new_points]
        if len(free):
            pw = transform(T_wc, self.camera.backproject(feats.uv[free], feats.depth[free]))
            for kp, p in zip(free, pw, strict=True):
                self.map.new_point(p, feats.desc[kp], kf, int(kp))
        self._ref_kf = kid
        self._frames_since_kf = 0
        self._peak_inliers = 0
        return kf

    def _cull_points(self, kf: KeyFrame) -> None:
        """ORB-SLAM's map point culling (:func:`fails_culling`). Only the map's ``touched`` points
        are tested (the rest passed when last tested and nothing they depend on has changed since), so the cost
        follows the local map, not the map; a point young enough to fail later by age stays touched."""
        points, young = self.map.points, set()
        for pid in sorted(self.map.touched):
            p = points.get(pid)
            if p is None:
                continue
            if fails_culling(p, kf.id):
                self.map.erase_point(pid)
            elif kf.id - p.ref_kf < CULL_AGE:
                young.add(pid)
        self.map.touched = young

    def _cull_keyframes(self, kf: KeyFrame) -> None:
        """ORB-SLAM's KeyFrameCulling: a keyframe covisible with the new one whose map points are nearly all
        (``culling_redundancy``) seen by ``culling_observers`` other keyframes adds nothing the map needs.
        The first keyframe (the map frame) and the new one stay."""
        for c in [k for k, _ in self.map.covisible(kf.id).most_common()]:
            if c == 0 or c == kf.id or c not in self.map.keyframes:
                continue
            if not self._redundant(c):
                continue
            anchor = next((k for k, _ in self.map.covisible(c).most_common() if k in self.map.keyframes), None)
            if anchor is None:
                continue
            self.map.cull_keyframe(c, anchor)
            if self.loop_closer is not None:
                self.loop_closer.forget(self.map.culled[c][2])
            self.culled_keyframes += 1

    def _redundant(self, kf_id: int) -> bool:
        """Whether ``culling_redundancy`` of the keyframe's map points are seen by ``culling_observers`` other
        keyframes. Stops at the first point past the share that can be spared: most keyframes are not redundant."""
        kc, points = self.cfg.keyframes, self.map.points
        ids = self.map.keyframes[kf_id].point_ids
        ids = ids[ids >= 0].tolist()
        # more lonely points than this fail the test whatever the count of valid points (<= len(ids)) is
        spare = (1.0 - kc.culling_redundancy) * len(ids) + 1e-6
        valid = lonely = 0
        for pid in ids:
            p = points.get(pid)
            if p is None:
                continue
            valid += 1
            if len(p.observations) - 1 < kc.culling_observers:
                lonely += 1
                if lonely > spare:
                    return False
        return valid > 0 and valid - lonely >= kc.culling_redundancy * valid

    def _after_keyframe(self, kf: KeyFrame) -> bool:
        """Local mapping, loop closing and the navigation map, run when a keyframe is inserted."""
        t0 = time.perf_counter()
        self._cull_points(kf)
        self._keyframes_since_ba += 1
        if self.cfg.ba.enabled and len(self.map.keyframes) >= 2 and self._keyframes_since_ba >= self.cfg.ba.every:
            self._keyframes_since_ba = 0
            if self._ba_async and self._ba_pending:
                self.ba_deferred += 1
                self._ba_deferred.append(kf.id)  # ORB-SLAM aborts the running adjustment; ours runs on, these after
            else:
                self._local_bundle_adjustment(kf.id)
        if self.cfg.keyframes.culling:
            self._cull_keyframes(kf)
        self._tick("local_ba", t0)
        closed = False
        if self.loop_closer is not None:
            t1 = time.perf_counter()
            closed = self.loop_closer.process(kf)
            self._tick("loop", t1)
        if self.navmap is not None:
            t2 = time.perf_counter()
            if not (closed and self.navmap.rebuild([*self.map.keyframes.values(), *self.map.culled_keyframes()])):
                self.navmap.insert(kf)
            self._tick("navmap", t2)
        return closed

    # ---- bundle adjustment, in this process or a worker ----------------------------------------------------
    def _local_bundle_adjustment(self, kf_id: int, also: tuple[int, ...] | list[int] = ()) -> None:
        """The local bundle adjustment of keyframe ``kf_id``'s window (``ba.window`` covisible keyframes), with
        the keyframes ``also`` added (those no adjustment has had yet)."""
        window = self.map.local_keyframes(kf_id, self.cfg.ba.window)
        window += [k for k in also if k not in window and k in self.map.keyframes]
        problem = build_problem(
            self.map, window, self.camera, self.cfg.orb.scale_factor, self.cfg.ba.pixel_sigma, self.cfg.ba.iterations
        )
        if problem is not None:
            self.adjust(problem, "local")

    def _poll_mapping(self) -> None:
        """``ba.worker: async``: write in the adjustments the worker has solved (never waits), then start the one
        a keyframe deferred while the worker was busy, over the newest keyframe's window."""
        t0 = time.perf_counter()
        applied = False
        while self._ba_pending and self._ba_process.ready():
            problem, kind = self._ba_pending.pop(0)
            self._record_ba(kind, apply_result(self.map, problem, self._ba_process.result()))
            applied = True
        if applied:
            self._map_epoch += 1
        if self._ba_deferred and not self._ba_pending:
            self._adjust_deferred()
        self._tick("local_ba", t0)

    def _adjust_deferred(self) -> None:
        """The local bundle adjustment of the newest keyframe's window with the deferred keyframes added."""
        deferred, self._ba_deferred = self._ba_deferred, []
        newest = max((k.id for k in self.map.keyframes.values() if k.map_id == self.map_id), default=None)
        if newest is not None:
            self._local_bundle_adjustment(newest, deferred)

    def adjust(self, problem: BAProblem, kind: str) -> dict | None:
        """Solve a bundle adjustment (``kind``: local, or global after a loop) and write it into the map now
        (``ba.worker: inline``: returns its statistics), or send it to the worker, to be written in at the next
        :meth:`sync_mapping` (``process``: returns None)."""
        if self._ba_process is None:
            return self._record_ba(kind, apply_result(self.map, problem, solve(problem, self._factors)))
        self._ba_process.submit(problem)
        self._ba_pending.append((problem, kind))
        return None

    def sync_mapping(self) -> None:
        """Write every bundle adjustment sent to the worker into the map, in order (waits for them). Called at
        fixed points of the sequence (a new keyframe, a loop correction, reading the trajectory), so the result
        does not depend on the worker's timing (``async``: the keyframes deferred meanwhile are adjusted too)."""
        if not self._ba_pending and not self._ba_deferred:
            return
        t0 = time.perf_counter()
        while self._ba_pending or self._ba_deferred:
            if not self._ba_pending:
                self._adjust_deferred()
                continue
            problem, kind = self._ba_pending.pop(0)
            self._record_ba(kind, apply_result(self.map, problem, self._ba_process.result()))
        self._map_epoch += 1
        self._tick("ba_wait", t0)

    def _record_ba(self, kind: str, stats: dict) -> dict:
        if kind == "global":
            self.loop_closer.last_global_ba = stats
        elif stats["keyframes"] or stats.get("failed") or stats.get("rejected"):
            self.ba_runs += 1
            self.ba_stalled += int(stats.get("iterations", 0) == 0)  # LM found no step: the window unchanged
        return stats

    def close(self) -> None:
        """Release the worker processes, if there are any (also done when the SLAM is collected)."""
        if self.navmap is not None and hasattr(self.navmap, "close"):
            self.navmap.close()
        if self._ba_process is not None:
            self._ba_process.close()

    # ---- results -----------------------------------------------------------------------------------------
    def trajectory(self) -> tuple[np.ndarray, np.ndarray, list[TrackingState]]:
        """Timestamps, camera poses (n, 4, 4) of every frame (re-anchored to corrected keyframes), states."""
        self.sync_mapping()
        T = []
        for f in self.frames:
            T_ref = self.map.keyframe_pose(f.keyframe)
            T.append(T_ref @ f.T_ref_c if T_ref is not None and f.state == TrackingState.OK else f.T_wc)
        return np.array([f.timestamp for f in self.frames]), np.array(T), [f.state for f in self.frames]
