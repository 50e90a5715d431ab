"""ORB features spread evenly over the image, as ORB-SLAM's extractor does.

OpenCV's ORB keeps the strongest FAST corners of each pyramid level, which cluster on a few textured
patches. Like ORB-SLAM we over-detect, then keep the strongest corners of each cell of a grid so the
kept features cover the image evenly. ORB-SLAM retries a cell with the low FAST threshold (7) where the
high one (20) finds nothing; here (``low_texture: everywhere``, the default) the low threshold detects
in every cell at once and the grid keeps each cell's strongest corners, which costs one pyramid pass
instead of two. The session-5 extractor (``low_texture: frame``) used the low threshold only when the
whole frame had fewer than ``n_features`` corners, so a faint surface beside a strong texture got no
features, and turning onto it lost the track with 1000 features in view (docs/slam.md).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np


@dataclass
class Features:
    """Keypoints of one frame (level-0 pixel coordinates) with descriptors and depth."""

    uv: np.ndarray  # (n, 2) float32
    octave: np.ndarray  # (n,) int
    desc: np.ndarray  # (n, 32) uint8
    depth: np.ndarray  # (n,) float32 metres, 0 = none
    angle: np.ndarray | None = None  # (n,) keypoint orientation, degrees

    def __len__(self) -> int:
        return len(self.uv)

    @classmethod
    def empty(cls) -> Features:
        return cls(
            np.zeros((0, 2), np.float32),
            np.zeros(0, int),
            np.zeros((0, 32), np.uint8),
            np.zeros(0, np.float32),
            np.zeros(0, np.float32),
        )


class ORBExtractor:
    """About ``n_features`` ORB features over ``n_levels`` levels (scale ``scale_factor``), grid-distributed."""

    def __init__(
        self,
        n_features: int = 1000,
        scale_factor: float = 1.2,
        n_levels: int = 8,
        ini_fast: int = 20,
        min_fast: int = 7,
        cell: int = 40,
        low_texture: str = "everywhere",
    ):
        if low_texture not in ("everywhere", "frame"):
            raise ValueError(f"low_texture must be 'everywhere' or 'frame', not {low_texture!r}")
        self.n_features, self.cell, self.low_texture = n_features, cell, low_texture
        self.scale_factor, self.n_levels = scale_factor, n_levels

        def orb(fast_threshold: int):  # over-detect 3x: the grid keeps n_features of them
            return cv2.ORB_create(
                nfeatures=3 * n_features,
                scaleFactor=scale_factor,
                nlevels=n_levels,
                fastThreshold=fast_threshold,
                edgeThreshold=19,
                patchSize=31,
            )

        self.strong, self.weak = orb(ini_fast), orb(min_fast)

    @classmethod
    def from_config(cls, cfg) -> ORBExtractor:
        """The extractor of an :class:`~toolkit.slam.config.ORBConfig` (the SLAM's settings)."""
        return cls(
            cfg.n_features, cfg.scale_factor, cfg.n_levels, cfg.ini_fast, cfg.min_fast, cfg.cell_px, cfg.low_texture
        )

    def _distribute(self, kps: list, shape: tuple[int, int]) -> list:
        """Keep the strongest keypoints per grid cell, round-robin over cells until n_features."""
        if len(kps) <= self.n_features:
            return kps
        h, w = shape
        cols = max(1, w // self.cell)
        pts = cv2.KeyPoint_convert(kps)  # in C++: a Python loop over 3000 keypoints cost ~4 ms a frame
        cell_id = np.minimum(pts[:, 1] // self.cell, h // self.cell) * cols + np.minimum(
            pts[:, 0] // self.cell, cols - 1
        )
        resp = np.fromiter((k.response for k in kps), np.float64, len(kps))
        order = np.lexsort((-resp, cell_id))  # by cell, strongest first
        cell_sorted = cell_id[order]
        rank = np.arange(len(order)) - np.searchsorted(cell_sorted, cell_sorted, side="left")
        keep = order[np.lexsort((-resp[order], rank))][: self.n_features]
        return [kps[i] for i in keep]

    def detect(self, gray: np.ndarray, depth: np.ndarray | None = None) -> Features:
        """Features of a greyscale uint8 image; ``depth`` (metres) samples each keypoint's depth."""
        if self.low_texture == "everywhere":
            kps = list(self.weak.detect(gray, None))
        else:
            kps = list(self.strong.detect(gray, None))
        if self.low_texture == "frame" and len(kps) < self.n_features:  # too few: retry at the low threshold
            seen = {(round(k.pt[0]), round(k.pt[1]), k.octave) for k in kps}
            kps += [k for k in self.weak.detect(gray, None) if (round(k.pt[0]), round(k.pt[1]), k.octave) not in seen]
        kps = self._distribute(kps, gray.shape)
        if not kps:
            return Features.empty()
        kps, desc = self.strong.compute(gray, kps)
        if desc is None or not kps:
            return Features.empty()
        uv = cv2.KeyPoint_convert(kps).astype(np.float32)
        octave = np.array([k.octave & 0xFF for k in kps], int)
        angle = np.array([k.angle for k in kps], np.float32)
        z = np.zeros(len(kps), np.float32)
        if depth is not None:
            r = np.clip(np.rint(uv[:, 1]).astype(int), 0, depth.shape[0] - 1)
            c = np.clip(np.rint(uv[:, 0]).astype(int), 0, depth.shape[1] - 1)
            z = depth[r, c].astype(np.float32)
            z[~np.isfinite(z)] = 0.0
        return Features(uv, octave, desc, z, angle)

    def feature_point_image(self, features: Features, shape: tuple[int, int]) -> np.ndarray:
        """The paper's binary feature-point image o_fpm: 1 at each keypoint, 0 elsewhere."""
        img = np.zeros(shape, np.uint8)
        r = np.clip(np.rint(features.uv[:, 1]).astype(int), 0, shape[0] - 1)
        c = np.clip(np.rint(features.uv[:, 0]).astype(int), 0, shape[1] - 1)
        img[r, c] = 1
        return img
