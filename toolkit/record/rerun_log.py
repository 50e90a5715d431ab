"""Rerun recordings of a recorded episode folder (``safenav view``).

On the ``frame`` timeline: the RGB image with the ORB keypoints of the SLAM's extractor drawn on it,
the depth, the binary feature-point image; in 3D (world frame) the ground-truth camera with its whole
trajectory, the estimated camera and its trajectory so far (the estimate is in the map frame, placed in
the world by the episode's start pose), and the frame's depth as coloured points at the estimated pose;
the 2D nav map as it grows (rebuilt from the recorded depth at the estimated poses every
``map_every`` frames by the same OctoMap projection; the last frame shows the map the robot planned
on), cropped to the explored area, with the robot, its waypoints, its trail and the A* path to the goal
(replanned on each rebuilt map, as the stack plans); scalar plots of the feature count, tracking state,
mode and reward. A default layout (blueprint) arranges the views.
"""

from __future__ import annotations

import os
from pathlib import Path

import cv2
import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from toolkit.errors import DataError
from toolkit.geometry import se2_to_matrix
from toolkit.progress import progress
from toolkit.record.frames import read_episode_info, read_frames_table
from toolkit.se3 import from_tum
from toolkit.slam.camera import PinholeCamera
from toolkit.slam.config import ORBConfig
from toolkit.slam.features import ORBExtractor

STATES = {"NOT_INITIALIZED": 0, "OK": 1, "RECENTLY_LOST": 2, "LOST": 3}
MODES = {"": -1, "normal": 0, "collision_avoidance": 1, "tracking_failure_avoidance": 2, "end_to_end": 3}


def _blueprint() -> rrb.Blueprint:
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(
                rrb.Spatial2DView(origin="camera/rgb", name="RGB + ORB keypoints"),
                rrb.Horizontal(
                    rrb.Spatial2DView(origin="camera/depth", name="depth"),
                    rrb.Spatial2DView(origin="camera/fpm", name="feature points"),
                ),
            ),
            rrb.Vertical(
                rrb.Spatial3DView(origin="world", name="trajectories"),
                rrb.Spatial2DView(origin="map", name="nav map"),
            ),
            rrb.Vertical(
                rrb.TimeSeriesView(origin="plots/features", name="ORB features"),
                rrb.TimeSeriesView(
                    origin="plots/tracking", name="tracking state (0 init, 1 OK, 2 recently lost, 3 lost)"
                ),
                rrb.TimeSeriesView(origin="plots/mode", name="mode (0 normal, 1 CA, 2 TFA)"),
                rrb.TimeSeriesView(origin="plots/reward", name="reward"),
            ),
            column_shares=[2, 2, 1],
        ),
        collapse_panels=True,
    )


def estimated_camera_poses(frames, T_map_world: np.ndarray) -> np.ndarray:
    """The estimated camera pose of every frame in the map frame (n, 4, 4): the SLAM's where it ran, else
    (ground-truth pose runs) the ground truth moved into the map frame."""
    slam = frames[[f"slam_{k}" for k in ("tx", "ty", "tz", "qx", "qy", "qz", "qw")]].to_numpy(float)
    gt = frames[[f"gt_{k}" for k in ("tx", "ty", "tz", "qx", "qy", "qz", "qw")]].to_numpy(float)
    return np.array(
        [from_tum(s) if np.isfinite(s).all() else T_map_world @ from_tum(g) for s, g in zip(slam, gt, strict=True)]
    )


def _map_points(folder: Path) -> np.ndarray:
    """An episode's ``map_points.npy`` ((n, 3) map frame; empty where the recording has none)."""
    path = folder / "map_points.npy"
    if not path.is_file():
        return np.zeros((0, 3), np.float32)
    try:
        points = np.load(path, allow_pickle=False)
    except (OSError, ValueError) as e:
        raise DataError(f"{path} is not a readable .npy file ({e}); record the episode again") from e
    if points.ndim != 2 or points.shape[1] != 3:
        raise DataError(f"{path} holds an array of shape {points.shape}, not (n, 3) map points")
    return points


class MapView:
    """The nav map image of a recorded episode, cropped to the explored area (1 m around the known cells of
    the final map), and the same map rebuilt frame by frame."""

    MARGIN_M = 1.0

    def __init__(self, folder: Path, T_map_camera0: np.ndarray):
        import yaml

        from toolkit.slam.config import NavMapConfig
        from toolkit.slam.navmap import NavMap

        meta = yaml.safe_load((folder / "navmap.yaml").read_text())
        self.final = np.load(folder / "navmap.npy")
        self.res, (self.ox, self.oy) = float(meta["resolution"]), meta["origin"][:2]
        known = np.argwhere(self.final != -1)
        n = self.final.shape[0]
        pad = int(self.MARGIN_M / self.res)
        (r0, c0), (r1, c1) = (known.min(0), known.max(0) + 1) if len(known) else ((0, 0), (n, n))
        self.rows = slice(max(r0 - pad, 0), min(r1 + pad, n))
        self.cols = slice(max(c0 - pad, 0), min(c1 + pad, self.final.shape[1]))
        band = meta.get("band_m")
        cfg = NavMapConfig(resolution=self.res)
        if band is not None:  # the run's band in metres -> the config's multiples of the camera height
            cfg = cfg.model_copy(update={"band": (band[0] / cfg.camera_height, band[1] / cfg.camera_height)})
        self.live = NavMap(cfg, T_map_camera0)
        if self.live.grid.shape != self.final.shape or not np.allclose(self.live.origin, (self.ox, self.oy)):
            self.live = None  # a map of other settings (size): only the final map can be shown

    def image(self, grid: np.ndarray) -> np.ndarray:
        """The cropped map as a map_server PNG would show it (first row = largest y)."""
        crop = grid[self.rows, self.cols]
        img = np.full(crop.shape, 205, np.uint8)
        img[crop == 0] = 254
        img[crop == 100] = 0
        return img[::-1]

    def path(self, grid: np.ndarray, start_xy, goal_xy, inflation_m: float) -> list[list[float]]:
        """The A* path the stack plans on ``grid`` from ``start_xy`` to ``goal_xy`` (map frame), in image
        coordinates; within the cropped area (a goal beyond it is approached to the crop's edge)."""
        from toolkit.planning.astar import plan_on_map

        origin = (self.ox + self.cols.start * self.res, self.oy + self.rows.start * self.res)
        plan = plan_on_map(grid[self.rows, self.cols], origin, self.res, start_xy, goal_xy, inflation_m)
        return [self.px(x, y) for x, y in plan.path] if plan.found else []

    def px(self, x: float, y: float) -> list[float]:
        """Image coordinates of a map-frame point in the cropped image."""
        c = (x - self.ox) / self.res - self.cols.start
        r = (y - self.oy) / self.res - self.rows.start
        return [c, (self.rows.stop - self.rows.start) - 1 - r]


def log_episode(
    folder: str | Path, save: str | Path | None = None, spawn: bool = False, map_every: int = 5
) -> Path | None:
    """Log one recorded episode; ``save`` writes an .rrd file, ``spawn`` opens the viewer; the nav map is
    rebuilt every ``map_every`` frames."""
    from toolkit.se3 import inv
    from toolkit.slam.navmap import DepthFrame

    folder = Path(folder)
    frames = read_frames_table(folder).to_pandas()
    ep = read_episode_info(folder)
    camera = PinholeCamera.from_yaml(folder / "camera.yaml")
    rec = rr.RecordingStream("safenav", recording_id=f"{folder.name}")
    if save is not None:
        rec.save(str(save))
    elif spawn:
        rec.spawn()
    rec.send_blueprint(_blueprint())
    o = ORBConfig()
    orb = ORBExtractor.from_config(o)
    start = ep["episode"]["start_position"]
    q = ep["episode"]["start_rotation"]
    yaw0 = 2 * np.arctan2(q[2], q[3])
    T_world_map = se2_to_matrix(start[0], start[1], yaw0)
    T_map_cam = estimated_camera_poses(frames, inv(T_world_map))
    gt = frames[[f"gt_{k}" for k in ("tx", "ty", "tz")]].to_numpy()
    rec.log("world/ground_truth", rr.LineStrips3D([gt], colors=[[40, 200, 40]], radii=0.01), static=True)
    goal = ep["episode"]["goals"][0]["position"]
    rec.log("world/goal", rr.Points3D([[goal[0], goal[1], 0.05]], radii=0.1, colors=[[250, 200, 0]]), static=True)
    points = _map_points(folder)
    if len(points):  # Nav-SLAM's map at the end of the episode, map frame -> world
        world_points = points @ T_world_map[:3, :3].T + T_world_map[:3, 3]
        rec.log("world/map_points", rr.Points3D(world_points, radii=0.008, colors=[[170, 170, 255]]), static=True)
    est_world = [T_world_map @ T for T in T_map_cam]
    est_xyz = np.array([T[:3, 3] for T in est_world])
    view = None
    if (folder / "navmap.npy").is_file() and (folder / "navmap.yaml").is_file() and len(frames):
        view = MapView(folder, T_map_cam[0])
    trail = []
    last = len(frames) - 1
    goal_map = (inv(T_world_map) @ np.array([goal[0], goal[1], 0.0, 1.0]))[:2]
    inflation = _inflation_m(folder)
    with progress() as bar:
        task = bar.add_task(f"recording {folder.name} for Rerun", total=len(frames))
        for i, (_, row) in enumerate(frames.iterrows()):
            bar.advance(task)
            rec.set_time("frame", sequence=int(row["frame"]))
            rec.set_time("time", duration=float(row["timestamp"]))
            name = f"{row['timestamp']:.6f}.png"
            rgb = cv2.cvtColor(cv2.imread(str(folder / "rgb" / name)), cv2.COLOR_BGR2RGB)
            depth = cv2.imread(str(folder / "depth" / name), cv2.IMREAD_UNCHANGED)
            rec.log("camera/rgb", rr.Image(rgb))
            feats = orb.detect(cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY))
            rec.log("camera/rgb/keypoints", rr.Points2D(feats.uv, radii=2.0, colors=[[255, 80, 0]]))
            rec.log("camera/depth", rr.DepthImage(depth, meter=camera.depth_scale))
            rec.log("camera/fpm", rr.Image(orb.feature_point_image(feats, rgb.shape[:2]) * 255))
            T = from_tum(row[[f"gt_{k}" for k in ("tx", "ty", "tz", "qx", "qy", "qz", "qw")]].to_numpy(float))
            rec.log("world/camera", rr.Transform3D(translation=T[:3, 3], mat3x3=T[:3, :3]))
            rec.log("world/camera", rr.Pinhole(image_from_camera=camera.K, width=camera.width, height=camera.height))
            E = est_world[i]
            rec.log("world/estimate_camera", rr.Transform3D(translation=E[:3, 3], mat3x3=E[:3, :3]))
            rec.log("world/estimate", rr.LineStrips3D([est_xyz[: i + 1]], colors=[[230, 60, 60]], radii=0.01))
            depth_m = depth.astype(np.float32) / camera.depth_scale
            cloud = camera.depth_cloud(depth_m, 8)
            colours = rgb[::8, ::8][depth_m[::8, ::8] > 0]
            rec.log("world/points", rr.Points3D(cloud @ E[:3, :3].T + E[:3, 3], colors=colours, radii=0.01))
            rec.log("plots/features", rr.Scalars(float(row["n_features"])))
            rec.log("plots/tracking", rr.Scalars(float(STATES.get(row["tracking_state"], -1))))
            rec.log("plots/mode", rr.Scalars(float(MODES.get(row["mode"], -1))))
            if np.isfinite(row["reward"]):
                rec.log("plots/reward", rr.Scalars(float(row["reward"])))
            if view is not None:
                here = (float(row["est_base_x"]), float(row["est_base_y"]))
                grid = None
                if i == last or view.live is None:
                    if i == last or i == 0:  # the map the robot planned on
                        grid = view.final
                elif i % map_every == 0:
                    view.live.insert(DepthFrame(T_map_cam[i], camera.depth_cloud(depth_m, 4)))
                    grid = view.live.grid
                if grid is not None:
                    rec.log("map", rr.Image(view.image(grid)))
                    path = view.path(grid, here, goal_map, inflation) if np.isfinite(here).all() else []
                    rec.log("map/path", rr.LineStrips2D([path] if path else [], colors=[[0, 190, 190]]))
                trail.append(view.px(*here))
                rec.log("map/trail", rr.LineStrips2D([trail], colors=[[230, 60, 60]]))
                rec.log("map/robot", rr.Points2D([trail[-1]], radii=4.0, colors=[[0, 120, 255]]))
                if np.isfinite(row["waypoint_x"]):
                    rec.log("map/waypoint", rr.Points2D([view.px(row["waypoint_x"], row["waypoint_y"])], radii=3.0))
    rec.flush()
    return Path(save) if save is not None else None


def _inflation_m(folder: Path) -> float:
    """A*'s inflation in the run that recorded ``folder`` (robot radius + margin, from the dataset's
    manifest; the defaults where it has none)."""
    import json

    from toolkit.planning.stack import StackConfig
    from toolkit.robot import RobotConfig

    radius, margin = RobotConfig().radius, StackConfig().inflation_margin
    manifest = folder.parent.parent / "manifest.json"
    try:
        cfg = json.loads(manifest.read_text())["config"]
        radius = float(cfg.get("env", {}).get("robot", {}).get("radius", radius))
        margin = float(cfg.get("stack", {}).get("inflation_margin", margin))
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        pass  # a folder outside a finished dataset: the defaults
    return radius + margin


def camera_height(gt: np.ndarray) -> float:
    return float(np.median(gt[:, 2])) if len(gt) else 0.45


def has_display() -> bool:
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))
