"""Building trackability maps: render the robot's view at sampled poses and count the SLAM extractor's
ORB features (the map itself, its file and its queries: :mod:`toolkit.scenes.trackability`)."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

import cv2
import numpy as np

from toolkit.errors import DataError
from toolkit.io import atomic_write_bytes
from toolkit.robot import Action, RobotConfig
from toolkit.scenes.occupancy import OccupancyGrid
from toolkit.scenes.spec import SceneSpec
from toolkit.scenes.trackability import FILE_NAME, TrackabilityConfig, TrackabilityMap, trackability_key
from toolkit.sim.kinematics import Pose2D
from toolkit.slam.config import ORBConfig, SlamConfig
from toolkit.slam.features import ORBExtractor


def map_key(spec: SceneSpec, robot: RobotConfig, orb: ORBConfig, cfg: TrackabilityConfig) -> str:
    """The key a scene's map must carry for these camera and extractor settings."""
    camera = robot.camera.model_dump(mode="json")
    return trackability_key(spec.dumps(), camera, orb.model_dump(mode="json"), cfg.resolution, cfg.headings)


@dataclass
class RenderedView:
    """One rendered view, kept so that the overlap of two views can be measured: its features with depth
    as world points, its camera pose, and its depth image at every DEPTH_STRIDE-th pixel."""

    DEPTH_STRIDE: ClassVar[int] = 4
    n_depth: int
    points_world: np.ndarray  # (n, 3) float32
    T_world_camera: np.ndarray  # 4x4
    depth_small: np.ndarray  # (h / stride, w / stride) float16, m
    camera: Any  # PinholeCamera

    def sees(self, other: RenderedView) -> int:
        """How many of ``other``'s features lie in this view (in its image, in front of it, not hidden
        behind something nearer). After a step from ``other`` to here, that is how many of the points the
        SLAM has from there it can find again: the overlap tracking lives on."""
        T = np.linalg.inv(self.T_world_camera)
        pc = other.points_world @ T[:3, :3].T + T[:3, 3]
        z = pc[:, 2]
        cam = self.camera
        with np.errstate(divide="ignore", invalid="ignore"):
            u = cam.fx * pc[:, 0] / z + cam.cx
            v = cam.fy * pc[:, 1] / z + cam.cy
        inside = (z > 0.1) & (u >= 0) & (u < cam.width) & (v >= 0) & (v < cam.height)
        s = self.DEPTH_STRIDE
        r = np.clip((v[inside] / s).astype(int), 0, self.depth_small.shape[0] - 1)
        c = np.clip((u[inside] / s).astype(int), 0, self.depth_small.shape[1] - 1)
        zz = z[inside]
        return int((np.abs(self.depth_small[r, c].astype(np.float32) - zz) < 0.05 + 0.05 * zz).sum())


class ViewProbe:
    """Renders the robot camera at any pose of a scene and counts ORB features (privileged: ground truth).

    With ``env`` it borrows a running episode's env (no second scene to build) and puts the robot back
    where it was after every view; without, it builds its own."""

    def __init__(self, spec: SceneSpec | None, robot: RobotConfig, orb: ORBConfig, env=None):
        from toolkit.sim.env import EnvConfig, make_env

        self._borrowed = env is not None
        if env is None:
            env = make_env(spec, [], config=EnvConfig(robot=robot))
            env.reset(seed=0)
        self.env = env
        self.extractor = ORBExtractor.from_config(orb)
        self.slam_cfg = SlamConfig(orb=orb)

    def view(self, x: float, y: float, yaw: float) -> tuple[np.ndarray, np.ndarray]:
        """RGB and depth of the robot camera at base pose (x, y, yaw)."""
        base = self.env.unwrapped
        saved = base.pose
        base.pose = Pose2D(float(x), float(y), float(yaw))
        base._place_robot()
        try:
            obs = base._render_rgbd()
        finally:
            if self._borrowed:
                base.pose = saved
                base._place_robot()
        return obs["rgb"][0].numpy(), obs["depth"][0].numpy()

    def counts(self, x: float, y: float, yaw: float) -> tuple[int, int]:
        """(all features, features with depth) of the view from base pose (x, y, yaw)."""
        rgb, depth = self.view(x, y, yaw)
        feats = self.extractor.detect(cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY), depth)
        return len(feats), int((feats.depth > 0).sum())

    def rendered_view(self, x: float, y: float, yaw: float) -> RenderedView:
        """The view from base pose (x, y, yaw) with what view-to-view overlap needs (see RenderedView)."""
        from toolkit.geometry import se2_to_matrix
        from toolkit.slam.camera import PinholeCamera

        rgb, depth = self.view(x, y, yaw)
        feats = self.extractor.detect(cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY), depth)
        robot = self.env.unwrapped.cfg.robot
        camera = PinholeCamera.from_config(robot.camera)
        T_wc = se2_to_matrix(x, y, yaw) @ robot.T_base_camera
        m = feats.depth > 0
        pc = camera.backproject(feats.uv[m], feats.depth[m])
        points = (pc @ T_wc[:3, :3].T + T_wc[:3, 3]).astype(np.float32)
        s = RenderedView.DEPTH_STRIDE
        return RenderedView(int(m.sum()), points, T_wc, np.ascontiguousarray(depth[::s, ::s], np.float16), camera)

    def slam_tracks_first_turns(self, x: float, y: float, yaw: float, turns: int = 3) -> bool:
        """Whether Nav-SLAM initialises on the view from (x, y, yaw) and keeps tracking through ``turns``
        left turns and, separately, ``turns`` right turns (many features on an aliasing or repeated texture
        pass a feature count but lose the track on the first moves)."""
        from toolkit.planning.stack import camera_motion
        from toolkit.slam.camera import PinholeCamera
        from toolkit.slam.system import NavSLAM, TrackingState

        robot = self.env.unwrapped.cfg.robot
        rgb0, depth0 = self.view(x, y, yaw)
        for action in (Action.TURN_LEFT, Action.TURN_RIGHT):
            slam = NavSLAM(PinholeCamera.from_config(robot.camera), self.slam_cfg, T_world_camera0=robot.T_base_camera)
            if slam.track(rgb0, depth0, 0.0).state != TrackingState.OK:
                return False
            v, w = robot.velocities(action)
            prior = camera_motion(robot.T_base_camera, v, w, robot.action_duration)
            pose = Pose2D(x, y, yaw)
            for k in range(1, turns + 1):
                pose, hit, _ = self.env.unwrapped.collision_world.move(pose, v, w, robot.action_duration, robot.radius)
                if hit:
                    break
                rgb, depth = self.view(pose.x, pose.y, pose.yaw)
                if slam.track(rgb, depth, k * robot.action_duration, prior).state != TrackingState.OK:
                    return False
        return True

    def close(self) -> None:
        if not self._borrowed:
            self.env.close()


def sampled_cells(grid: OccupancyGrid, radius: float, resolution: float) -> tuple[np.ndarray, tuple[float, float]]:
    """The trackability grid over the ground-truth map's extent: which cells' centres the robot fits at."""
    x0, y0 = grid.origin
    rows = int(np.ceil(grid.shape[0] * grid.resolution / resolution))
    cols = int(np.ceil(grid.shape[1] * grid.resolution / resolution))
    sampled = np.zeros((rows, cols), bool)
    for r in range(rows):
        for c in range(cols):
            x, y = x0 + (c + 0.5) * resolution, y0 + (r + 0.5) * resolution
            sampled[r, c] = grid.clearance_at(x, y) > radius
    return sampled, (x0, y0)


def build_trackability(
    spec: SceneSpec,
    grid: OccupancyGrid,
    robot: RobotConfig,
    orb: ORBConfig,
    cfg: TrackabilityConfig,
    probe: ViewProbe | None = None,
    on_progress: Callable[[int, int], None] | None = None,
) -> tuple[TrackabilityMap, dict]:
    """Render every sampled pose of a scene; returns the map and its cost (views, seconds)."""
    t0 = time.perf_counter()
    sampled, origin = sampled_cells(grid, robot.radius, cfg.resolution)
    shape = (*sampled.shape, cfg.headings)
    tmap = TrackabilityMap(
        np.zeros(shape, np.uint16),
        np.zeros(shape, np.uint16),
        sampled,
        cfg.resolution,
        origin,
        map_key(spec, robot, orb, cfg),
    )
    own = probe is None
    probe = probe or ViewProbe(spec, robot, orb)
    poses = tmap.poses()
    try:
        for i, (r, c, k, x, y, yaw) in enumerate(poses):
            tmap.n_features[r, c, k], tmap.n_depth[r, c, k] = probe.counts(x, y, yaw)
            if on_progress is not None:
                on_progress(i + 1, len(poses))
    finally:
        if own:
            probe.close()
    return tmap, {"views": len(poses), "seconds": round(time.perf_counter() - t0, 2)}


def load_or_build(
    scene_dir: Path,
    spec: SceneSpec,
    grid: OccupancyGrid,
    robot: RobotConfig,
    orb: ORBConfig,
    cfg: TrackabilityConfig,
    probe: ViewProbe | None = None,
) -> tuple[TrackabilityMap, bool]:
    """The scene's map from ``scene_dir``, rebuilt (and saved, with its figure) when missing, corrupt or
    stale. Returns (map, rebuilt)."""
    path = scene_dir / FILE_NAME
    key = map_key(spec, robot, orb, cfg)
    try:
        return TrackabilityMap.load(path, expected_key=key), False
    except DataError:
        pass
    tmap, _ = build_trackability(spec, grid, robot, orb, cfg, probe)
    tmap.save(path)
    _, png = cv2.imencode(".png", tmap.to_image())
    atomic_write_bytes(scene_dir / "trackability.png", png.tobytes())
    return tmap, True
