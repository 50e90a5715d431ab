"""The trackability map of a scene: how many ORB features the robot's camera sees from each pose.

The map samples the free space on a square grid (``resolution`` m, cells where the robot fits) times
``headings`` evenly spaced camera headings, and stores per sample the number of ORB features the SLAM's
own extractor (same settings, full camera resolution) finds in the rendered view, all of them
(``n_features``: the paper's N_track, what the mode switch reads) and those with valid depth
(``n_depth``: what RGB-D tracking can use). Queries interpolate bilinearly in position (over sampled
cells only) and linearly in heading.

File ``scenes/<scene_id>/trackability.npz`` (numpy, no pickles; docs/formats.md): arrays
``n_features`` and ``n_depth`` (uint16, rows x cols x headings; rows = y, cols = x), ``sampled`` (bool,
rows x cols) and ``meta`` (UTF-8 JSON as uint8: format, resolution, origin of cell (0, 0)'s lower-left
corner, headings, the key). The key is a hash of what the counts depend on (the scene, the camera, the
extractor settings, the grid); a map whose key differs from the one expected is stale and is rebuilt by
``safenav generate`` or refused with an error that says so, never used silently.
"""

from __future__ import annotations

import hashlib
import io
import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pydantic import Field

from toolkit.config import StrictModel
from toolkit.errors import DataError
from toolkit.io import atomic_write_bytes

TRACKABILITY_FORMAT = "safenav-trackability/1"
FILE_NAME = "trackability.npz"


class TrackabilityConfig(StrictModel):
    """Which poses a scene's trackability map samples, and what a trackable start is."""

    enabled: bool = Field(True, description="build the map (and check start views) in safenav generate")
    resolution: float = Field(0.5, ge=0.1, le=2.0, description="grid step of the sampled positions, m")
    headings: int = Field(12, ge=4, le=72, description="camera headings per position (12: every 30 deg)")
    min_start_features: int = Field(
        400,
        ge=0,
        description="ORB features with depth that an episode's first view needs (Nav-SLAM initialises with 300)",
    )
    check_slam_turns: int = Field(
        3,
        ge=0,
        le=15,
        description="a start is also checked by Nav-SLAM tracking this many left turns and, separately, right turns "
        "from its view (0: feature count only)",
    )
    workers: int = Field(2, ge=1, le=64, description="processes rendering scenes in parallel")


def trackability_key(scene_json: str, camera: dict, extractor: dict, resolution: float, headings: int) -> str:
    """The hash of everything a map's counts depend on."""
    blob = json.dumps(
        {
            "format": TRACKABILITY_FORMAT,
            "scene": hashlib.sha256(scene_json.encode()).hexdigest(),
            "camera": camera,
            "extractor": extractor,
            "resolution": resolution,
            "headings": headings,
        },
        sort_keys=True,
    )
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


@dataclass
class TrackabilityMap:
    """Feature counts over positions x headings of one scene (see the module docstring)."""

    n_features: np.ndarray  # (rows, cols, headings) uint16
    n_depth: np.ndarray  # (rows, cols, headings) uint16
    sampled: np.ndarray  # (rows, cols) bool
    resolution: float
    origin: tuple[float, float]
    key: str

    @property
    def headings(self) -> int:
        return self.n_features.shape[2]

    def heading(self, k: int) -> float:
        """Yaw (rad) of heading index ``k``."""
        return 2 * math.pi * k / self.headings

    def cell_center(self, row: int, col: int) -> tuple[float, float]:
        return self.origin[0] + (col + 0.5) * self.resolution, self.origin[1] + (row + 0.5) * self.resolution

    def poses(self) -> list[tuple[int, int, int, float, float, float]]:
        """(row, col, k, x, y, yaw) of every sample, in storage order."""
        out = []
        for r, c in np.argwhere(self.sampled):
            x, y = self.cell_center(int(r), int(c))
            out += [(int(r), int(c), k, x, y, self.heading(k)) for k in range(self.headings)]
        return out

    # ---- queries -----------------------------------------------------------------------------------
    def at(self, x: float | np.ndarray, y: float | np.ndarray, yaw: float | np.ndarray, depth: bool = True):
        """Predicted feature count at (x, y, yaw) (arrays broadcast): features with depth, or all of them."""
        counts = (self.n_depth if depth else self.n_features).astype(np.float32)
        x, y, yaw = np.broadcast_arrays(*(np.asarray(v, float) for v in (x, y, yaw)))
        u = (x - self.origin[0]) / self.resolution - 0.5  # continuous col of cell centres
        v = (y - self.origin[1]) / self.resolution - 0.5
        h = (np.mod(yaw, 2 * math.pi) / (2 * math.pi)) * self.headings
        k0 = np.floor(h).astype(int) % self.headings
        k1 = (k0 + 1) % self.headings
        th = h - np.floor(h)
        c0, r0 = np.floor(u).astype(int), np.floor(v).astype(int)
        fu, fv = u - c0, v - r0
        total = np.zeros(x.shape, np.float32)
        weight = np.zeros(x.shape, np.float32)
        rows, cols = self.sampled.shape
        for dr, wr in ((0, 1 - fv), (1, fv)):
            for dc, wc in ((0, 1 - fu), (1, fu)):
                rr, cc = np.clip(r0 + dr, 0, rows - 1), np.clip(c0 + dc, 0, cols - 1)
                inside = (r0 + dr >= 0) & (r0 + dr < rows) & (c0 + dc >= 0) & (c0 + dc < cols)
                w = wr * wc * (inside & self.sampled[rr, cc])
                val = (1 - th) * counts[rr, cc, k0] + th * counts[rr, cc, k1]
                total += w * val
                weight += w
        out = np.where(weight > 1e-6, total / np.maximum(weight, 1e-6), 0.0)
        return float(out) if out.ndim == 0 else out

    def per_position(self, reduce: str = "max") -> np.ndarray:
        """(rows, cols) of the best or worst heading's count with depth (NaN where not sampled)."""
        agg = self.n_depth.max(axis=2) if reduce == "max" else self.n_depth.min(axis=2)
        return np.where(self.sampled, agg.astype(np.float32), np.nan)

    # ---- files -------------------------------------------------------------------------------------
    def save(self, path: str | Path) -> Path:
        meta = {
            "format": TRACKABILITY_FORMAT,
            "resolution": self.resolution,
            "origin": list(self.origin),
            "headings": self.headings,
            "key": self.key,
            "frame": "world, z up; rows = y, cols = x; heading k at yaw 2 pi k / headings",
        }
        buf = io.BytesIO()
        np.savez_compressed(
            buf,
            n_features=self.n_features.astype(np.uint16),
            n_depth=self.n_depth.astype(np.uint16),
            sampled=self.sampled.astype(bool),
            meta=np.frombuffer(json.dumps(meta, sort_keys=True).encode(), np.uint8),
        )
        return atomic_write_bytes(path, buf.getvalue())

    @classmethod
    def load(cls, path: str | Path, expected_key: str | None = None) -> TrackabilityMap:
        """Read a map; a missing, corrupt or (with ``expected_key``) stale file is a :class:`DataError`."""
        path = Path(path)
        fix = "run `safenav generate <dataset config>` again to (re)build it"
        if not path.is_file():
            raise DataError(f"trackability map {path} does not exist; {fix}")
        try:
            with np.load(path, allow_pickle=False) as z:
                meta = json.loads(bytes(z["meta"]).decode())
                n_features, n_depth, sampled = z["n_features"], z["n_depth"], z["sampled"]
        except (OSError, ValueError, KeyError, json.JSONDecodeError, UnicodeDecodeError) as e:
            raise DataError(f"trackability map {path} is corrupt ({type(e).__name__}: {e}); {fix}") from e
        if meta.get("format") != TRACKABILITY_FORMAT:
            raise DataError(f"{path} is not a trackability map of format {TRACKABILITY_FORMAT}; {fix}")
        if n_features.shape != n_depth.shape or n_features.shape[:2] != sampled.shape:
            raise DataError(f"trackability map {path} has inconsistent array shapes; {fix}")
        if expected_key is not None and meta["key"] != expected_key:
            raise DataError(
                f"trackability map {path} is stale: it was built for other scene, camera or extractor settings "
                f"(key {meta['key']}, expected {expected_key}); {fix}"
            )
        return cls(n_features, n_depth, sampled, float(meta["resolution"]), tuple(meta["origin"]), meta["key"])

    def to_image(self, px_per_cell: int = 12, good: float = 600.0) -> np.ndarray:
        """A top-down BGR figure: best heading (left) and worst heading (right), red = few features,
        green = many (``good`` or more with depth); unsampled cells grey; the top row is max y."""
        import cv2

        panels = []
        for reduce in ("max", "min"):
            v = self.per_position(reduce)
            t = np.clip(np.nan_to_num(v, nan=0.0) / good, 0, 1)
            img = np.zeros((*v.shape, 3), np.uint8)
            img[..., 1] = (60 + 180 * t).astype(np.uint8)
            img[..., 2] = (230 * (1 - t)).astype(np.uint8)
            img[np.isnan(v)] = (90, 90, 90)
            img = cv2.resize(img[::-1], None, fx=px_per_cell, fy=px_per_cell, interpolation=cv2.INTER_NEAREST)
            label = "best heading" if reduce == "max" else "worst heading"
            cv2.putText(img, label, (4, 14), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (255, 255, 255), 1, cv2.LINE_AA)
            panels.append(img)
        gap = np.full((panels[0].shape[0], 6, 3), 255, np.uint8)
        return np.hstack([panels[0], gap, panels[1]])
