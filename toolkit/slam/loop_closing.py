"""Loop closing: bag-of-words place recognition, geometric verification, GTSAM pose-graph optimisation.

For each new keyframe:

1. **Detection.** Its BoW vector (the vocabulary of :mod:`toolkit.slam.vocabulary`) is scored against
   all keyframes through an inverted index. Candidates must be at least ``min_keyframe_gap`` keyframes
   older, not covisible, and score above both ``min_score`` and the lowest score of the keyframe's own
   covisible neighbours (ORB-SLAM's adaptive threshold).
2. **Verification.** The keyframe's descriptors are matched to the map points of the candidate and its
   covisible keyframes; PnP RANSAC and the motion-only refinement must leave ``min_inliers`` inliers.
   That gives the keyframe's pose in the old part of the map: the loop constraint.
3. **Correction.** A pose graph over all keyframes (GTSAM ``BetweenFactorPose3``): consecutive
   keyframes and covisible pairs (>= 30 shared points) keep their current relative poses, the loop edge
   asks for the verified one, the first keyframe is fixed; Levenberg-Marquardt. Every map point moves
   with its reference keyframe; the matched points of the loop are fused (the new duplicates replaced by
   the old points), so tracking continues on the old map.
4. **Global bundle adjustment** (ORB-SLAM2's): every keyframe and point in the local BA's factor graph,
   the first keyframe fixed, ``global_ba_iterations`` LM iterations.
"""

from __future__ import annotations

from collections import defaultdict

import gtsam
import numpy as np
from gtsam.symbol_shorthand import X

from toolkit.se3 import inv, rotation_angle, transform
from toolkit.slam.bundle_adjustment import FIXED_POSE_NOISE, build_problem
from toolkit.slam.map import KeyFrame
from toolkit.slam.matching import match_ratio
from toolkit.slam.vocabulary import DEFAULT_VOCABULARY, Vocabulary

BETWEEN_SIGMAS = np.array([0.01, 0.01, 0.01, 0.02, 0.02, 0.02])  # rad, rad, rad, m, m, m
COVISIBILITY_EDGE_MIN = 30


class LoopCloser:
    def __init__(self, slam, vocabulary: Vocabulary | str | None = None):
        self.slam = slam
        if vocabulary is None:
            vocabulary = slam.cfg.loop.vocabulary or DEFAULT_VOCABULARY
        self.voc = vocabulary if isinstance(vocabulary, Vocabulary) else Vocabulary.load(vocabulary)
        self.inverted: dict[int, set[int]] = defaultdict(set)
        self.loops: list[tuple[int, int, int]] = []  # (current kf, matched kf, inliers)
        self.last_global_ba: dict | None = None  # statistics of the last global BA
        self._vectors: dict[int, tuple[np.ndarray, np.ndarray]] = {}  # keyframe id -> Vocabulary.as_vector
        self.verifications = 0  # candidates verified
        self.gated = 0  # of which the gate turned away (``loop.gate_matches``)

    def _scores(self, bow: dict[int, float]) -> dict[int, float]:
        kfs = self.slam.map.keyframes
        cands = {k for w in bow for k in self.inverted.get(w, ())}
        query = Vocabulary.as_vector(bow)
        return {k: Vocabulary.score_vectors(query, self._vector(kfs[k])) for k in cands if k in kfs}

    def _vector(self, kf: KeyFrame) -> tuple[np.ndarray, np.ndarray]:
        """A keyframe's bag of words as arrays, made once (its bow does not change)."""
        vec = self._vectors.get(kf.id)
        if vec is None:
            vec = self._vectors[kf.id] = Vocabulary.as_vector(kf.bow)
        return vec

    def forget(self, kf: KeyFrame) -> None:
        """Drop a culled keyframe from the inverted index."""
        for w in kf.bow:
            self.inverted[w].discard(kf.id)
        self._vectors.pop(kf.id, None)

    def candidates(self, descriptors: np.ndarray, exclude=(), top: int = 5) -> list[int]:
        """Keyframes most similar to a set of descriptors (relocalisation)."""
        scores = self._scores(self.voc.transform(descriptors))
        return [k for k, _ in sorted(scores.items(), key=lambda kv: -kv[1]) if k not in exclude][:top]

    def process(self, kf: KeyFrame) -> bool:
        cfg = self.slam.cfg.loop
        kf.bow = self.voc.transform(kf.features.desc)
        m = self.slam.map
        covis = m.covisible(kf.id)
        scores = self._scores(kf.bow)
        for w in kf.bow:
            self.inverted[w].add(kf.id)
        own = self._vector(kf)
        neighbour = [Vocabulary.score_vectors(own, self._vector(m.keyframes[c])) for c in covis if c in m.keyframes]
        threshold = max(cfg.min_score, min(neighbour) if neighbour else 0.0)
        cands = [
            k
            for k, s in sorted(scores.items(), key=lambda kv: -kv[1])
            if s >= threshold and k not in covis and kf.id - k >= cfg.min_keyframe_gap
        ]
        for cand in cands[:3]:
            self.verifications += 1
            verified = self._verify(kf, cand)
            if verified is None:
                continue
            self.slam.sync_mapping()  # the correction starts from the adjusted map (ORB-SLAM stops local mapping)
            merge = m.keyframes[cand].map_id != kf.map_id
            # within a map the correction must look like drift; a map started after a loss sits wherever the
            # prediction put it, so merging asks for twice the inliers instead
            if (merge and verified[2] >= 2 * cfg.min_inliers) or (
                not merge and self._plausible_correction(kf, cand, verified[0])
            ):
                T_wc_loop, fused, inliers = verified
                self._correct(kf, cand, T_wc_loop)
                if merge:
                    self._merge(kf.map_id, m.keyframes[cand].map_id)
                self._fuse(kf, fused)
                self._global_bundle_adjustment()
                self.loops.append((kf.id, cand, inliers))
                self.slam.loop_closures += 1
                return True
        return False

    def _verify(self, kf: KeyFrame, cand: int):
        m, cfg = self.slam.map, self.slam.cfg
        if cfg.loop.gate_matches and not self._passes_gate(kf, cand, cfg.loop.gate_matches):
            self.gated += 1
            return None
        local = m.local_keyframes(cand, 5)
        local = [k for k in local if kf.id - k >= cfg.loop.min_keyframe_gap // 2]
        ids = np.array(m.points_of(local), int)
        if len(ids) < cfg.loop.min_inliers:
            return None
        P = np.array([m.points[i].position for i in ids])
        D = np.array([m.points[i].descriptor for i in ids])
        f = kf.features
        angles = np.array([m.points[i].angle for i in ids], np.float32)
        pairs = self.slam._consistent(match_ratio(f.desc, D, ratio=cfg.tracking.match_ratio)[:, ::-1], angles, f)[
            :, ::-1
        ]
        if len(pairs) < cfg.loop.min_inliers:
            return None
        T_cw, mask = self.slam._pnp(P[pairs[:, 1]], f.uv[pairs[:, 0]])
        if T_cw is None:
            return None
        T_wc, inl = self.slam._refine(inv(T_cw), pairs[mask][:, ::-1], P, f)
        if len(inl) < cfg.loop.min_inliers:
            return None
        return T_wc, [(int(kp), int(ids[row])) for row, kp in inl], len(inl)

    def _passes_gate(self, kf: KeyFrame, cand: int, needed: int) -> bool:
        """Whether the keyframe's descriptors find ``needed`` ratio-test matches among the candidate keyframe's own
        points (a third of the local map the verification matches against: most candidates fail here, cheaply)."""
        m = self.slam.map
        ids = [int(i) for i in m.keyframes[cand].point_ids if i >= 0 and i in m.points]
        if len(ids) < needed:
            return False
        D = np.array([m.points[i].descriptor for i in ids])
        return len(match_ratio(kf.features.desc, D, ratio=self.slam.cfg.tracking.match_ratio)) >= needed

    def _plausible_correction(self, kf: KeyFrame, cand: int, T_wc_loop: np.ndarray) -> bool:
        """Drift grows with the distance travelled: a loop that asks for a correction far larger than
        ``max_drift_ratio`` x that distance is a false match (repeated texture), not drift."""
        cfg = self.slam.cfg.loop
        ids = [k for k in sorted(self.slam.map.keyframes) if cand <= k <= kf.id]
        pos = np.array([self.slam.map.keyframes[k].T_wc[:3, 3] for k in ids])
        travelled = float(np.linalg.norm(np.diff(pos, axis=0), axis=1).sum()) if len(pos) > 1 else 0.0
        d = inv(kf.T_wc) @ T_wc_loop
        angle = np.degrees(rotation_angle(d[:3, :3]))
        turned = sum(
            np.degrees(rotation_angle((inv(self.slam.map.keyframes[a].T_wc) @ self.slam.map.keyframes[b].T_wc)[:3, :3]))
            for a, b in zip(ids[:-1], ids[1:], strict=True)
        )
        return (
            np.linalg.norm(d[:3, 3]) <= 0.05 + cfg.max_drift_ratio * travelled
            and angle <= 2.0 + cfg.max_drift_ratio * turned
        )

    def _correct(self, kf: KeyFrame, cand: int, T_wc_loop: np.ndarray) -> None:
        m = self.slam.map
        ids = sorted(m.keyframes)
        noise = gtsam.noiseModel.Diagonal.Sigmas(BETWEEN_SIGMAS)
        graph, values = gtsam.NonlinearFactorGraph(), gtsam.Values()
        old = {k: m.keyframes[k].T_wc.copy() for k in ids}
        for k in ids:
            values.insert(X(k), gtsam.Pose3(old[k]))
        graph.add(gtsam.PriorFactorPose3(X(ids[0]), gtsam.Pose3(old[ids[0]]), FIXED_POSE_NOISE))
        edges = set()
        for a, b in zip(ids[:-1], ids[1:], strict=True):
            if m.keyframes[a].map_id == m.keyframes[b].map_id:  # a new map is not tied to the one it follows
                edges.add((a, b))
        for k in ids:
            for other, n in m.covisible(k).items():
                if n >= COVISIBILITY_EDGE_MIN and other in old and (min(k, other), max(k, other)) != (cand, kf.id):
                    edges.add((min(k, other), max(k, other)))
        for a, b in edges:
            graph.add(gtsam.BetweenFactorPose3(X(a), X(b), gtsam.Pose3(inv(old[a]) @ old[b]), noise))
        graph.add(gtsam.BetweenFactorPose3(X(cand), X(kf.id), gtsam.Pose3(inv(old[cand]) @ T_wc_loop), noise))
        params = gtsam.LevenbergMarquardtParams()
        params.setMaxIterations(50)
        result = gtsam.LevenbergMarquardtOptimizer(graph, values, params).optimize()
        for k in ids:
            m.keyframes[k].T_wc = result.atPose3(X(k)).matrix()
        for p in m.points.values():
            ref = p.ref_kf if p.ref_kf in old else next(iter(p.observations))
            correction = m.keyframes[ref].T_wc @ inv(old[ref])
            p.position = transform(correction, p.position[None])[0]

    def _merge(self, newer: int, older: int) -> None:
        """After the loop's correction moved map ``newer`` onto ``older``: one map from now on."""
        for kf in self.slam.map.keyframes.values():
            if kf.map_id == newer:
                kf.map_id = older
        if self.slam.map_id == newer:
            self.slam.map_id = older
        self.slam.maps_merged += 1

    def _global_bundle_adjustment(self) -> None:
        """ORB-SLAM2's global BA after the pose graph: every keyframe and point, the first keyframe fixed
        (it defines the map frame, the robot's start)."""
        slam, iterations = self.slam, self.slam.cfg.loop.global_ba_iterations
        ids = sorted(slam.map.keyframes)
        if iterations == 0 or len(ids) < 3:
            return
        problem = build_problem(
            slam.map, ids[1:], slam.camera, slam.cfg.orb.scale_factor, slam.cfg.ba.pixel_sigma, iterations
        )
        if problem is None:
            self.last_global_ba = {"keyframes": 0, "points": 0, "removed": 0}
        else:  # solved now, or in the worker beside the next frames (``ba.worker: process``)
            slam.adjust(problem, "global")

    def _fuse(self, kf: KeyFrame, matches: list[tuple[int, int]]) -> None:
        """Replace the keyframe's new points by the loop's old ones (observations move to the old point)."""
        m = self.slam.map
        for kp, old_pid in matches:
            new_pid = int(kf.point_ids[kp])
            if new_pid == old_pid or old_pid not in m.points:
                continue
            if new_pid >= 0 and new_pid in m.points:
                for k, i in list(m.points[new_pid].observations.items()):
                    if k not in m.points[old_pid].observations and k in m.keyframes:
                        m.points[old_pid].observations[k] = i
                        m.keyframes[k].point_ids[i] = old_pid
                m.points.pop(new_pid, None)
            else:
                m.add_observation(old_pid, kf, kp)
            kf.point_ids[kp] = old_pid
