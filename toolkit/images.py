"""Image helpers shared by the demo, recorders and viewers."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from toolkit.io import atomic_write_bytes


def depth_to_color(depth: np.ndarray, max_depth: float = 6.0) -> np.ndarray:
    """Turbo-coloured RGB picture of a metric depth image; invalid (0) pixels black."""
    norm = np.clip(depth / max_depth, 0, 1)
    img = cv2.applyColorMap((255 * (1 - norm)).astype(np.uint8), cv2.COLORMAP_TURBO)
    img[depth <= 0] = 0
    return cv2.cvtColor(img, cv2.COLOR_BGR2RGB)


def write_png(path: str | Path, rgb_or_gray: np.ndarray) -> Path:
    """Write an RGB (HxWx3) or single-channel (8/16-bit) image as PNG, atomically."""
    img = rgb_or_gray
    if img.ndim == 3:
        img = cv2.cvtColor(img, cv2.COLOR_RGB2BGR)
    ok, buf = cv2.imencode(".png", img)
    if not ok:
        raise ValueError(f"could not encode {path}")
    return atomic_write_bytes(path, buf.tobytes())
