"""Robot and camera parameters (paper "Simulation setup", "Action space" and Table 1)."""

from __future__ import annotations

import math
from enum import IntEnum

import numpy as np
from pydantic import Field, model_validator

from toolkit.config import StrictModel
from toolkit.geometry import T_world_camera_from_base


class Action(IntEnum):
    """The paper's four discrete actions; each is executed for ``action_duration`` seconds."""

    FORWARD = 0  # (v_max, 0)
    TURN_LEFT = 1  # (v_min, +omega)
    TURN_RIGHT = 2  # (v_min, -omega)
    BACKWARD = 3  # (-v_max, 0)


class CameraConfig(StrictModel):
    """Pinhole RGB-D camera on the robot, looking along the robot's heading."""

    width: int = Field(640, ge=16, le=4096, description="pixels")
    height: int = Field(480, ge=16, le=4096, description="pixels")
    hfov_deg: float = Field(57.0, gt=1, lt=179, description="horizontal field of view (Kinect v1: 57)")
    mount_height: float = Field(0.45, gt=0, le=3.0, description="camera height above the floor, m")
    mount_forward: float = Field(
        0.15,
        ge=0,
        le=2.0,
        description="camera ahead of the base centre, m: at the front of the body as on the paper's robot, so "
        "the depth image's minimum (d_min, Th_depth) measures the gap in front of the body",
    )
    near: float = Field(
        0.1, gt=0, le=10.0, description="nearest valid depth, m; a nearer surface reads this (the sensor saturates)"
    )
    far: float = Field(10.0, gt=0, le=100.0, description="farthest valid depth, m; beyond it depth is 0 (invalid)")

    @property
    def fx(self) -> float:
        return (self.width / 2) / math.tan(math.radians(self.hfov_deg) / 2)

    @property
    def intrinsic(self) -> np.ndarray:
        """3x3 K as SAPIEN takes it: square pixels, principal point at the image centre, pixel centres at
        half-integer coordinates (OpenGL)."""
        return np.array([[self.fx, 0.0, self.width / 2], [0.0, self.fx, self.height / 2], [0.0, 0.0, 1.0]])

    @property
    def intrinsic_opencv(self) -> np.ndarray:
        """The same camera with OpenCV's convention (pixel centres at integers): c = size / 2 - 0.5.
        Use this K with image pixel indices (OpenCV, ORB-SLAM, TUM tools); measured from SAPIEN's
        position buffer to 1e-5 px."""
        K = self.intrinsic
        K[0, 2] -= 0.5
        K[1, 2] -= 0.5
        return K


class RobotConfig(StrictModel):
    """A disc-shaped mobile base with the paper's velocity limits."""

    radius: float = Field(0.18, gt=0, le=2.0, description="footprint radius, m")
    height: float = Field(0.55, gt=0, le=3.0, description="body height: obstacles below it can be hit, m")
    v_max: float = Field(0.2, gt=0, le=5.0, description="forward / backward speed, m/s (Table 1)")
    v_min: float = Field(0.1, ge=0, le=5.0, description="speed while turning, m/s (Table 1)")
    omega_deg: float = Field(
        12.0,
        gt=0,
        le=180.0,
        description="heading change per turn action, degrees (Table 1's "
        "'12', read as 12 deg per 0.5 s action = 24 deg/s)",
    )
    action_duration: float = Field(0.5, gt=0, le=10.0, description="seconds each action is executed")
    camera: CameraConfig = CameraConfig()

    @model_validator(mode="after")
    def _camera_on_body(self) -> RobotConfig:
        if self.camera.mount_forward > self.radius:
            raise ValueError(
                f"camera.mount_forward {self.camera.mount_forward} m lies outside the body (radius {self.radius} m); "
                "mount the camera at most `radius` ahead of the centre"
            )
        return self

    @property
    def T_base_camera(self) -> np.ndarray:
        """4x4 optical-frame camera pose in the base frame (x right, y down, z forward = base +x)."""
        return T_world_camera_from_base(np.eye(4), self.camera.mount_height, self.camera.mount_forward)

    @property
    def omega(self) -> float:
        """Angular velocity while turning, rad/s."""
        return math.radians(self.omega_deg) / self.action_duration

    def velocities(self, action: Action | int) -> tuple[float, float]:
        """(v, omega) of a discrete action."""
        a = Action(int(action))
        return {
            Action.FORWARD: (self.v_max, 0.0),
            Action.TURN_LEFT: (self.v_min, self.omega),
            Action.TURN_RIGHT: (self.v_min, -self.omega),
            Action.BACKWARD: (-self.v_max, 0.0),
        }[a]
