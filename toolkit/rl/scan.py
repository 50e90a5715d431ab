"""A range scan from the depth image, for mode networks without image trunks (not in the paper).

Why: the clones of the pixel networks reach 0.07 success on the test split, colliding in two runs of three,
with 15,840 demonstration frames of four apartments for three ResNet-18 trunks, and their errors compound in
states no demonstration visited (recording on the renderer with expert labels: about 3 frames a second). A
network that reads geometry instead of pixels can learn where it drives in a simulator without a renderer
(:mod:`toolkit.flat`), at about 150 labelled frames a second a process, on as many generated apartments as
wanted.

The scan: ``bins`` bearings evenly over the camera's horizontal field of view (bin 0 the rightmost, bearings
counter-clockwise as yaw), each the horizontal distance from the camera to the nearest depth pixel whose
height above the floor lies between ``min_height`` and the robot's height (the obstacles the body can hit),
clipped to ``range_m`` and divided by it (1: nothing within reach). The flat simulator casts the same rays
against the obstacle footprints, with the camera's vertical view (a box lower than the view's lower edge at
its distance is not seen). ``modes`` read it in place of their image inputs; ``bins: 0`` (the default)
keeps the paper's inputs.
"""

from __future__ import annotations

import math
from functools import lru_cache
from typing import Annotated

import numpy as np
from pydantic import Field, field_validator

from toolkit.config import StrictModel
from toolkit.rl.modes import Mode, modes_with_waypoint
from toolkit.robot import CameraConfig, RobotConfig

PIXEL_STRIDE = 4  # every 4th pixel of each row and column: 160 x 120 of a 640 x 480 image


class ScanConfig(StrictModel):
    """``observation.scan`` of a policy: off (``bins: 0``) keeps the paper's observations."""

    bins: Annotated[int, Field(ge=0, le=256)] = Field(0, description="bearings over the field of view; 0: off")
    range_m: float = Field(3.0, gt=0, le=10.0, description="m from the camera: farther reads as 1")
    min_height: float = Field(0.05, ge=0, le=1.0, description="m above the floor: lower pixels are floor")
    modes: tuple[Mode, ...] = Field(
        (Mode.NORMAL, Mode.COLLISION_AVOIDANCE),
        description="the modes whose networks read the scan (and the nav-map rays, if on) instead of images",
    )
    texture: bool = Field(
        False,
        description="also read, per bin, how textured the view is there: the frame's ORB keypoints with depth in "
        "the bin's image columns / texture_full, at most 1 (the flat simulator: the share of the bin's rays whose "
        "first surface seen, or the floor before it, has a textured material)",
    )
    texture_full: int = Field(10, ge=1, le=1000, description="keypoints with depth that make a bin fully textured")

    @field_validator("modes")
    @classmethod
    def _with_nonspatial(cls, modes: tuple[Mode, ...]) -> tuple[Mode, ...]:
        return modes_with_waypoint(modes, "the scan")

    def used_by(self, mode: Mode) -> int:
        """The scan bins ``mode``'s network reads in place of images (0: it reads images)."""
        return self.bins if mode in self.modes else 0


def bin_bearings(camera: CameraConfig, bins: int) -> np.ndarray:
    """(bins,) centre bearings, rad, counter-clockwise from the optical axis (bin 0 the rightmost)."""
    half = math.radians(camera.hfov_deg) / 2
    edges = np.linspace(-half, half, bins + 1)
    return (edges[:-1] + edges[1:]) / 2


@lru_cache(maxsize=8)
def _pixel_geometry(hfov_deg: float, shape: tuple[int, int], bins: int) -> tuple[np.ndarray, ...]:
    """Per sampled pixel: its bin, horizontal range per metre of depth, and height drop per metre of depth."""
    h, w = shape
    fx = (w / 2) / math.tan(math.radians(hfov_deg) / 2)
    cx, cy = w / 2 - 0.5, h / 2 - 0.5
    v, u = np.mgrid[0:h:PIXEL_STRIDE, 0:w:PIXEL_STRIDE].astype(np.float64)
    xn, yn = (u - cx) / fx, (v - cy) / fx  # square pixels
    bearing = -np.arctan(xn)  # right of the axis is clockwise
    half = math.radians(hfov_deg) / 2
    which = np.clip(((bearing + half) / (2 * half) * bins).astype(int), 0, bins - 1)
    return which.ravel(), np.sqrt(1 + xn**2).ravel(), yn.ravel()


def keypoint_texture(uv: np.ndarray, depth: np.ndarray, camera: CameraConfig, cfg: ScanConfig) -> np.ndarray:
    """(bins,) float32 in [0, 1]: per bin, the keypoints with depth (pixel ``uv``, (n, 2) at the camera's
    resolution; ``depth`` (n,), 0 = none) whose column lies in it, / ``texture_full``, clipped to 1."""
    out = np.zeros(cfg.bins, np.float32)
    keep = np.asarray(depth) > 0
    if cfg.bins == 0 or not keep.any():
        return out
    u = np.asarray(uv, np.float64)[keep, 0]
    bearing = -np.arctan((u - (camera.width / 2 - 0.5)) / camera.fx)
    half = math.radians(camera.hfov_deg) / 2
    which = np.clip(((bearing + half) / (2 * half) * cfg.bins).astype(int), 0, cfg.bins - 1)
    counts = np.bincount(which, minlength=cfg.bins)
    return np.minimum(counts / cfg.texture_full, 1.0).astype(np.float32)


def depth_scan(depth: np.ndarray, robot: RobotConfig, cfg: ScanConfig) -> np.ndarray:
    """(bins,) float32 in [0, 1] from a metric depth image (0 = invalid) of the robot's level camera."""
    out = np.ones(cfg.bins, np.float32)
    if cfg.bins == 0:
        return out
    which, range_per_m, drop_per_m = _pixel_geometry(robot.camera.hfov_deg, depth.shape[:2], cfg.bins)
    z = depth[::PIXEL_STRIDE, ::PIXEL_STRIDE].ravel().astype(np.float64)
    height = robot.camera.mount_height - drop_per_m * z
    obstacle = (z > 0) & (height > cfg.min_height) & (height < robot.height)
    dist = np.full(cfg.bins, cfg.range_m)
    np.minimum.at(dist, which[obstacle], z[obstacle] * range_per_m[obstacle])
    return (np.clip(dist, 0.0, cfg.range_m) / cfg.range_m).astype(np.float32)
