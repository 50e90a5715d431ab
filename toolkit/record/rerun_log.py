"""Rerun recordings of a recorded episode folder (``safenav view``).

On the ``frame`` timeline: the RGB image with the ORB keypoints of the SLAM's extractor drawn on it,
the depth, the binary feature-point image; the camera in 3D (world frame) with the ground-truth and the
estimated trajectory (the estimate is in the map frame, placed in the world by the episode's start
pose); the final 2D nav map with the robot, its waypoints and its trail; scalar plots of the feature
count, tracking state, mode and reward. A default layout (blueprint) arranges the views.
"""

from __future__ import annotations

import os
from pathlib import Path

import cv2
import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from toolkit.geometry import se2_to_matrix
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


def log_episode(folder: str | Path, save: str | Path | None = None, spawn: bool = False) -> Path | None:
    """Log one recorded episode; ``save`` writes an .rrd file, ``spawn`` opens the viewer."""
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
    gt = frames[[f"gt_{k}" for k in ("tx", "ty", "tz")]].to_numpy()
    est_cols = [f"est_base_{k}" for k in ("x", "y")]
    est_xy = frames[est_cols].to_numpy()
    est_world = (T_world_map[:2, :2] @ est_xy.T).T + T_world_map[:2, 3]
    rec.log("world/ground_truth", rr.LineStrips3D([gt], colors=[[40, 200, 40]], radii=0.01), static=True)
    est3 = np.c_[est_world, np.full(len(est_world), camera_height(gt))]
    rec.log("world/estimate", rr.LineStrips3D([est3], colors=[[230, 60, 60]], radii=0.01), static=True)
    goal = ep["episode"]["goals"][0]["position"]
    rec.log("world/goal", rr.Points3D([[goal[0], goal[1], 0.05]], radii=0.1, colors=[[250, 200, 0]]), static=True)
    navmap_png, meta = folder / "navmap.png", folder / "navmap.yaml"
    px = None
    if navmap_png.is_file() and meta.is_file():
        import yaml

        m = yaml.safe_load(meta.read_text())
        res, (ox, oy) = float(m["resolution"]), m["origin"][:2]
        img = cv2.imread(str(navmap_png), cv2.IMREAD_GRAYSCALE)
        rec.log("map", rr.Image(img), static=True)

        def px(x: float, y: float) -> list[float]:  # the PNG's first row is the map's top (largest y)
            return [(x - ox) / res, img.shape[0] - 1 - (y - oy) / res]

    trail = []
    for _, row in frames.iterrows():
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
        rec.log("plots/features", rr.Scalars(float(row["n_features"])))
        rec.log("plots/tracking", rr.Scalars(float(STATES.get(row["tracking_state"], -1))))
        rec.log("plots/mode", rr.Scalars(float(MODES.get(row["mode"], -1))))
        if np.isfinite(row["reward"]):
            rec.log("plots/reward", rr.Scalars(float(row["reward"])))
        if px is not None:
            trail.append(px(row["est_base_x"], row["est_base_y"]))
            rec.log("map/trail", rr.LineStrips2D([trail], colors=[[230, 60, 60]]))
            rec.log("map/robot", rr.Points2D([trail[-1]], radii=4.0, colors=[[0, 120, 255]]))
            if np.isfinite(row["waypoint_x"]):
                rec.log("map/waypoint", rr.Points2D([px(row["waypoint_x"], row["waypoint_y"])], radii=3.0))
    rec.flush()
    return Path(save) if save is not None else None


def camera_height(gt: np.ndarray) -> float:
    return float(np.median(gt[:, 2])) if len(gt) else 0.45


def has_display() -> bool:
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))
