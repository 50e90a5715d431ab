"""The SLAM map: keyframes, map points, and the covisibility between keyframes."""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field

import numpy as np

from toolkit.se3 import inv
from toolkit.slam.features import Features
from toolkit.slam.kernels import distinctive_index


@dataclass
class MapPoint:
    id: int
    position: np.ndarray  # world, m
    descriptor: np.ndarray  # (32,) uint8, the most representative of its observations
    angle: float  # keypoint orientation (deg) of that representative observation
    ref_kf: int  # the keyframe that created it
    observations: dict[int, int] = field(default_factory=dict)  # keyframe id -> keypoint index
    n_visible: int = 1  # frames in whose view it fell
    n_found: int = 1  # frames that matched it
    bad: bool = False

    @property
    def found_ratio(self) -> float:
        return self.n_found / max(self.n_visible, 1)


@dataclass
class KeyFrame:
    id: int
    frame: int  # index of the frame in the sequence
    timestamp: float
    T_wc: np.ndarray  # camera to world
    features: Features
    point_ids: np.ndarray  # (n,) map point per keypoint, -1 = none
    depth_cloud: np.ndarray  # (m, 3) camera-frame points for the navigation map
    bow: dict[int, float] = field(default_factory=dict)
    map_id: int = 0  # the map (Atlas segment) it belongs to; maps merge when a loop links them


class Map:
    def __init__(self):
        self.points: dict[int, MapPoint] = {}
        self.keyframes: dict[int, KeyFrame] = {}
        # culled keyframe -> (anchor keyframe, pose relative to it, the keyframe): frames tracked against it and
        # its depth cloud (the nav map) follow the anchor's corrections
        self.culled: dict[int, tuple[int, np.ndarray, KeyFrame]] = {}
        self._next_point = 0
        # points whose culling test may have changed since they last passed it (new, seen by a frame, an
        # observation or their reference keyframe lost): point culling checks these, not the whole map
        self.touched: set[int] = set()

    def new_point(self, position: np.ndarray, descriptor: np.ndarray, kf: KeyFrame, kp: int) -> MapPoint:
        angle = float(kf.features.angle[kp]) if kf.features.angle is not None else 0.0
        p = MapPoint(self._next_point, position.astype(float), descriptor.copy(), angle, kf.id, {kf.id: kp})
        self.points[p.id] = p
        kf.point_ids[kp] = p.id
        self._next_point += 1
        self.touched.add(p.id)
        return p

    def add_observation(self, point_id: int, kf: KeyFrame, kp: int) -> None:
        p = self.points[point_id]
        p.observations[kf.id] = kp
        kf.point_ids[kp] = point_id
        self.update_descriptor(p)

    def update_descriptor(self, p: MapPoint) -> None:
        """ORB-SLAM's distinctive descriptor: the observation with the least median distance to the others."""
        obs = [(self.keyframes[k].features, i) for k, i in p.observations.items() if k in self.keyframes]
        if not obs:
            return
        descs = np.array([f.desc[i] for f, i in obs])
        best = len(obs) - 1 if len(obs) < 3 else distinctive_index(descs)
        f, i = obs[best]
        p.descriptor = descs[best]
        p.angle = float(f.angle[i]) if f.angle is not None else 0.0

    def erase_point(self, point_id: int) -> None:
        p = self.points.pop(point_id, None)
        if p is None:
            return
        for k, i in p.observations.items():
            kf = self.keyframes.get(k)
            if kf is not None and kf.point_ids[i] == point_id:
                kf.point_ids[i] = -1

    def cull_keyframe(self, kf_id: int, anchor_id: int) -> None:
        """Remove a redundant keyframe; its observations leave its points (a point it created is handed to
        another observer), and its pose stays known relative to ``anchor_id``."""
        kf = self.keyframes.pop(kf_id)
        self.culled[kf_id] = (anchor_id, inv(self.keyframes[anchor_id].T_wc) @ kf.T_wc, kf)
        for pid in kf.point_ids:
            p = self.points.get(int(pid)) if pid >= 0 else None
            if p is None or p.observations.pop(kf_id, None) is None:
                continue
            self.touched.add(p.id)
            if not p.observations:
                self.points.pop(p.id)
                continue
            if p.ref_kf == kf_id:
                p.ref_kf = anchor_id if anchor_id in p.observations else next(iter(p.observations))
            self.update_descriptor(p)

    def keyframe_pose(self, kf_id: int) -> np.ndarray | None:
        """A keyframe's current pose, culled ones through their anchors; None for an unknown id."""
        if kf_id in self.keyframes:
            return self.keyframes[kf_id].T_wc
        if kf_id not in self.culled:
            return None
        anchor, T_anchor_kf, _ = self.culled[kf_id]
        T = self.keyframe_pose(anchor)
        return None if T is None else T @ T_anchor_kf

    def culled_keyframes(self) -> list[KeyFrame]:
        """The culled keyframes at their current poses (for rebuilding the navigation map)."""
        out = []
        for kid, (_, _, kf) in self.culled.items():
            kf.T_wc = self.keyframe_pose(kid)
            out.append(kf)
        return out

    def covisible(self, kf_id: int) -> Counter:
        """Other keyframes sharing map points with ``kf_id``, with the number shared."""
        pts = self.points
        seen = [pts[p].observations for p in self.keyframes[kf_id].point_ids.tolist() if p >= 0 and p in pts]
        count = Counter(k for observations in seen for k in observations)
        count.pop(kf_id, None)  # the others keep their order of first sight (most_common's tie order)
        return count

    def local_keyframes(self, kf_id: int, n: int) -> list[int]:
        return [kf_id] + [k for k, _ in self.covisible(kf_id).most_common(n - 1)]

    def points_of(self, kf_ids: list[int]) -> list[int]:
        """The map points the keyframes see, each once, in order of first sight (keyframes in the given order)."""
        if not kf_ids:
            return []
        ids = np.concatenate([self.keyframes[k].point_ids for k in kf_ids])
        ids = ids[ids >= 0]
        _, first = np.unique(ids, return_index=True)
        pts = self.points
        return [p for p in ids[np.sort(first)].tolist() if p in pts and not pts[p].bad]
