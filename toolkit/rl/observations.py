"""The network inputs of a mode from one frame (paper "Observation space").

The 640x480 frame is resized to ``size`` (H, W) for the trunks (the CPU default 120x160; the paper's
full resolution is a config value): RGB with area averaging, scaled to [0, 1]; depth with nearest
neighbours (no blending across edges and invalid pixels), divided by the camera's far plane; the binary
feature-point image o_fpm drawn directly at the input resolution (a cell is 1 when a keypoint of the
SLAM's extractor falls in it: max-pooling of the full-resolution image). The non-spatial input is
(o_dis, o_angle) of the waypoint (eq. 5-6), or of the goal for the end-to-end baseline. With
``map_rays`` (not in the paper, off by default) the modes it names also read range rays on the robot's nav
map (:mod:`toolkit.rl.map_rays`), as ``rays``.
"""

from __future__ import annotations

from typing import Annotated

import cv2
import numpy as np
import torch
from pydantic import Field

from toolkit.config import StrictModel
from toolkit.rl.map_rays import MapRaysConfig
from toolkit.rl.modes import MODE_INPUTS, Mode
from toolkit.rl.scan import ScanConfig

Pixels = Annotated[int, Field(ge=16, le=1024)]  # a network input side: bounds the memory of a batch


class ObservationConfig(StrictModel):
    size: tuple[Pixels, Pixels] = Field((120, 160), description="(H, W) of the network inputs (paper: 480x640)")
    map_rays: MapRaysConfig = Field(
        MapRaysConfig(), description="range rays on the nav map: a memory of the sides (not in the paper; off)"
    )
    scan: ScanConfig = Field(
        ScanConfig(), description="a depth range scan in place of the images of some modes (not in the paper; off)"
    )


def feature_point_image(uv: np.ndarray, frame_shape: tuple[int, int], size: tuple[int, int]) -> np.ndarray:
    """o_fpm at ``size``: 1 where a keypoint (pixel coordinates of a ``frame_shape`` image) falls."""
    h, w = size
    img = np.zeros(size, np.float32)
    if len(uv):
        r = np.clip((uv[:, 1] * h / frame_shape[0]).astype(int), 0, h - 1)
        c = np.clip((uv[:, 0] * w / frame_shape[1]).astype(int), 0, w - 1)
        img[r, c] = 1.0
    return img


def mode_inputs(
    mode: Mode,
    rgb: np.ndarray,
    depth: np.ndarray,
    keypoints: np.ndarray,
    target: tuple[float, float] | None,
    far: float,
    cfg: ObservationConfig,
    rays: np.ndarray | None = None,
    scan: np.ndarray | None = None,
    texture: np.ndarray | None = None,
) -> dict[str, np.ndarray]:
    """The arrays (C, H, W) of the mode's spatial inputs and its non-spatial (o_dis, o_angle); ``rays``
    (:func:`toolkit.rl.map_rays.map_rays`) for a mode that ``cfg.map_rays`` gives them; ``scan``
    (:func:`toolkit.rl.scan.depth_scan`) for a mode that ``cfg.scan`` gives it, in place of the images, and with
    ``cfg.scan.texture`` its ``texture`` (:func:`toolkit.rl.scan.keypoint_texture`)."""
    spatial, nonspatial = MODE_INPUTS[mode]
    if cfg.scan.used_by(mode):
        if scan is None or len(scan) != cfg.scan.bins:
            got = None if scan is None else len(scan)
            raise ValueError(f"mode {mode.value} reads a {cfg.scan.bins}-bin scan; got {got}")
        spatial = ()
    h, w = cfg.size
    out: dict[str, np.ndarray] = {}
    if "rgb" in spatial:
        chw = cv2.resize(rgb, (w, h), interpolation=cv2.INTER_AREA).transpose(2, 0, 1)
        # C order (a transposed view stacks into strided batches, on which convolution backward crashed)
        out["rgb"] = np.ascontiguousarray(chw, dtype=np.float32) / 255
    if "depth" in spatial:
        d = cv2.resize(depth, (w, h), interpolation=cv2.INTER_NEAREST)
        out["depth"] = (np.clip(d, 0, far) / far)[None].astype(np.float32)
    if "fpm" in spatial:
        out["fpm"] = feature_point_image(keypoints, depth.shape[:2], cfg.size)[None]
    if nonspatial is not None:
        if target is None:
            raise ValueError(f"mode {mode.value} needs a {nonspatial} (o_dis, o_angle)")
        out["nonspatial"] = np.asarray(target, np.float32)
    if cfg.map_rays.used_by(mode):
        if rays is None or len(rays) != cfg.map_rays.count:
            got = None if rays is None else len(rays)
            raise ValueError(f"mode {mode.value} reads {cfg.map_rays.count} map rays; got {got}")
        out["rays"] = np.asarray(rays, np.float32)
    if cfg.scan.used_by(mode):
        out["scan"] = np.asarray(scan, np.float32)
        if cfg.scan.texture:
            if texture is None or len(texture) != cfg.scan.bins:
                got = None if texture is None else len(texture)
                raise ValueError(f"mode {mode.value} reads a {cfg.scan.bins}-bin texture with its scan; got {got}")
            out["texture"] = np.asarray(texture, np.float32)
    return out


def batch(items: list[dict[str, np.ndarray]]) -> dict[str, torch.Tensor]:
    """Stack per-frame inputs into tensors with a leading batch dimension."""
    return {k: torch.from_numpy(np.ascontiguousarray(np.stack([it[k] for it in items]))) for k in items[0]}
