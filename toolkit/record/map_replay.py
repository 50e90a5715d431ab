"""The nav map of a recorded episode as the stack had it at each frame, rebuilt from the recorded depth.

Inputs that read the robot's own map (``observation.map_rays``) are not stored in recordings: they depend
on settings chosen when cloning. They are rebuilt as the ground-truth-pose stack builds its map
(:class:`toolkit.planning.stack.NavStack`): every ``stack.map_every``-th frame's depth (``pixel_stride``)
ray-cast into a :class:`toolkit.slam.navmap.NavMap` at the frame's recorded pose (``est_base_*``, the map
frame), before that frame's action. For a recording made with Nav-SLAM in the loop, whose map took
keyframes only, this is the same projection at the same estimated poses on a denser set of frames.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from pydantic import ValidationError

from toolkit.errors import DataError
from toolkit.geometry import se2_to_matrix
from toolkit.planning.local import NavMapView
from toolkit.planning.stack import StackConfig
from toolkit.robot import RobotConfig
from toolkit.slam.camera import PinholeCamera
from toolkit.slam.navmap import DepthFrame, NavMap


def recording_settings(dataset_root: Path) -> tuple[StackConfig, RobotConfig]:
    """The stack and robot settings a recorded dataset was made with (its manifest's config)."""
    manifest = dataset_root / "manifest.json"
    try:
        cfg = json.loads(manifest.read_text())["config"]
        return StackConfig.model_validate(cfg.get("stack", {})), RobotConfig.model_validate(cfg["env"]["robot"])
    except (OSError, KeyError, ValueError, ValidationError) as e:
        raise DataError(
            f"{manifest}: cannot read the recording's stack and robot settings ({e}); nav-map inputs "
            "(observation.map_rays) need them: record the dataset again with this version"
        ) from e


class RecordedNavMap:
    """Replays one recorded episode's nav map; :meth:`view_at` only moves forward in time."""

    def __init__(self, folder: Path, frames, stack: StackConfig, robot: RobotConfig):
        self.folder, self.frames, self.stack = folder, frames, stack
        self.camera = PinholeCamera.from_yaml(folder / "camera.yaml")
        self.T_base_camera = robot.T_base_camera
        self.navmap = NavMap(stack.slam.navmap, self.T_base_camera)
        self._next = 0  # the first frame not inserted yet

    def pose(self, i: int) -> tuple[float, float, float]:
        row = self.frames.iloc[i]
        return float(row["est_base_x"]), float(row["est_base_y"]), float(row["est_base_yaw"])

    def view_at(self, i: int, depth_of) -> NavMapView:
        """The map as the robot planned on it at frame ``i``; ``depth_of(j)``: frame j's depth in metres."""
        if i < self._next - 1:
            raise ValueError(f"{self.folder}: frame {i} asked after frame {self._next - 1}; replay in order")
        for j in range(self._next, i + 1):
            pose = self.pose(j)
            if j % self.stack.map_every == 0 and np.isfinite(pose).all():
                T_map_camera = se2_to_matrix(*pose) @ self.T_base_camera
                cloud = self.camera.depth_cloud(depth_of(j), self.stack.slam.navmap.pixel_stride)
                self.navmap.insert(DepthFrame(T_map_camera, cloud))
        self._next = max(self._next, i + 1)
        return NavMapView(self.navmap.grid, self.navmap.origin, self.navmap.cfg.resolution)
