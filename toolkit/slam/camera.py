"""The pinhole RGB-D camera model of the SLAM (paper eq. 1)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from toolkit.errors import DataError

# Intrinsics of the TUM RGB-D benchmark cameras (from the benchmark's documentation), for real sequences.
TUM_PRESETS = {
    "tum1": (517.3, 516.5, 318.6, 255.3),
    "tum2": (520.9, 521.0, 325.1, 249.7),
    "tum3": (535.4, 539.2, 320.1, 247.6),
}


@dataclass(frozen=True)
class PinholeCamera:
    fx: float
    fy: float
    cx: float
    cy: float
    width: int
    height: int
    depth_scale: float = 5000.0  # s of eq. (1): stored 16-bit depth / s = metres (TUM convention)
    baseline: float = 0.08  # virtual stereo baseline (m) for the RGB-D "right" coordinate, as ORB-SLAM2

    @classmethod
    def from_config(cls, camera) -> PinholeCamera:
        """The SLAM's model of a simulated ``CameraConfig`` (OpenCV pixel convention)."""
        K = camera.intrinsic_opencv
        return cls(K[0, 0], K[1, 1], K[0, 2], K[1, 2], camera.width, camera.height)

    @property
    def K(self) -> np.ndarray:
        return np.array([[self.fx, 0, self.cx], [0, self.fy, self.cy], [0, 0, 1.0]])

    @property
    def bf(self) -> float:
        return self.baseline * self.fx

    def backproject(self, uv: np.ndarray, z: np.ndarray) -> np.ndarray:
        """Camera-frame points (n, 3) of pixels ``uv`` (n, 2) at depths ``z`` metres (eq. 1)."""
        x = (uv[:, 0] - self.cx) * z / self.fx
        y = (uv[:, 1] - self.cy) * z / self.fy
        return np.stack([x, y, z], axis=1)

    def depth_cloud(self, depth: np.ndarray, stride: int = 1) -> np.ndarray:
        """Camera-frame points (m, 3) of every ``stride``-th pixel with valid (> 0) depth, metres."""
        vv, uu = np.mgrid[0 : depth.shape[0] : stride, 0 : depth.shape[1] : stride]
        z = depth[::stride, ::stride]
        ok = z > 0
        return self.backproject(np.stack([uu[ok], vv[ok]], 1).astype(np.float32), z[ok]).astype(np.float32)

    def project(self, p_cam: np.ndarray) -> np.ndarray:
        """Pixel coordinates (n, 2) of camera-frame points (n, 3) with z > 0."""
        return np.stack(
            [self.fx * p_cam[:, 0] / p_cam[:, 2] + self.cx, self.fy * p_cam[:, 1] / p_cam[:, 2] + self.cy], 1
        )

    def to_yaml(self) -> str:
        values = {k: getattr(self, k) for k in self.__dataclass_fields__}
        return yaml.safe_dump(
            {k: int(v) if k in ("width", "height") else float(v) for k, v in values.items()}, sort_keys=True
        )

    @classmethod
    def from_yaml(cls, path: str | Path) -> PinholeCamera:
        path = Path(path)
        if not path.is_file():
            raise DataError(
                f"camera file {path} not found (a TUM folder written by the toolkit has camera.yaml; "
                f"for a real TUM sequence pass --camera {'|'.join(TUM_PRESETS)})"
            )
        need = "a mapping with fx, fy, cx, cy, width, height (numbers; optional baseline, depth_scale)"
        try:
            values = yaml.safe_load(path.read_text(encoding="utf-8"))
        except (UnicodeDecodeError, yaml.YAMLError) as e:
            raise DataError(f"camera file {path} is not a readable YAML text file ({type(e).__name__}): {need}") from e
        fields = set(cls.__dataclass_fields__)
        if not isinstance(values, dict) or not {"fx", "fy", "cx", "cy", "width", "height"} <= set(values):
            raise DataError(f"camera file {path} is not {need}")
        unknown = sorted(set(map(str, values)) - fields)
        if unknown:
            raise DataError(f"camera file {path} has unknown keys {unknown}: it needs {need}")
        try:
            cam = {k: (int(v) if k in ("width", "height") else float(v)) for k, v in values.items()}
        except (TypeError, ValueError, OverflowError) as e:
            raise DataError(f"camera file {path}: a value is not a finite number ({e}); it needs {need}") from e
        positive = (cam["fx"], cam["fy"], cam["width"], cam["height"])
        if not all(math.isfinite(v) for v in cam.values()) or min(positive) <= 0:
            raise DataError(f"camera file {path}: values must be finite, and fx, fy, width and height positive")
        return cls(**cam)

    @classmethod
    def from_file(cls, path: str | Path) -> PinholeCamera:
        """A camera.yaml (fx, fy, cx, cy, width, height[, baseline, depth_scale]) or a text file with one line
        ``fx fy cx cy width height`` (TUM-style ``camera.txt``; ``#`` starts a comment)."""
        path = Path(path)
        if path.suffix.lower() in (".yaml", ".yml"):
            return cls.from_yaml(path)
        try:
            text = path.read_text(encoding="utf-8")
        except UnicodeDecodeError as e:
            raise DataError(f"camera file {path} is not a text file: pass a camera.yaml or a camera.txt") from e
        except OSError as e:
            raise DataError(f"camera file {path} cannot be read ({e.strerror})") from e
        rows = [ln.split("#")[0].split() for ln in text.splitlines()]
        rows = [r for r in rows if r]
        try:
            values = [float(v) for v in rows[0]] if len(rows) == 1 else []
        except ValueError:
            values = []
        if len(values) == 6 and not (all(map(math.isfinite, values)) and min(values[0], values[1], *values[4:]) > 0):
            values = []
        if len(values) != 6:
            raise DataError(
                f"{path}: a camera text file needs one line 'fx fy cx cy width height' (6 numbers), or use a "
                "camera.yaml with those keys"
            )
        fx, fy, cx, cy, w, h = values
        return cls(fx, fy, cx, cy, width=int(w), height=int(h))

    @classmethod
    def preset(cls, name: str, width: int = 640, height: int = 480) -> PinholeCamera:
        if name not in TUM_PRESETS:
            raise DataError(f"unknown camera preset '{name}'; use one of {sorted(TUM_PRESETS)} or a camera.yaml")
        return cls(*TUM_PRESETS[name], width=width, height=height)
