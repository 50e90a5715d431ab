"""ORB-SLAM3 (through the optional ``pyorbslam3`` bindings, GPL-3.0) as a peer of Nav-SLAM.

``safenav slam SEQ --backend orbslam3 --out DIR`` tracks a TUM RGB-D folder with ORB-SLAM3's RGB-D
mode, using the same camera, ORB settings (1000 features, 8 levels x 1.2, FAST 20/7) and a DBoW2
text vocabulary, and writes the same trajectory and metrics files as Nav-SLAM (ATE after SE(3)
alignment and in the start frame, tracking states), so ``safenav bench slam`` can put the two side
by side. ORB-SLAM3 needs a vocabulary of depth >= 4 (``safenav slam vocab ... --levels 4``, or the
original ``ORBvoc.txt``): pass it with ``--vocabulary`` or ``PYORBSLAM3_VOCAB``.
"""

from __future__ import annotations

import os
import tempfile
import time
from pathlib import Path

import numpy as np

from toolkit.errors import ConfigError, DataError
from toolkit.io import atomic_write_text, json_text
from toolkit.metrics.trajectory import associate, ate
from toolkit.slam.camera import PinholeCamera
from toolkit.slam.config import ORBConfig
from toolkit.slam.tum import read_sequence, read_trajectory, write_trajectory

STATE_NAMES = {"OK": "OK", "OK_KLT": "OK", "RECENTLY_LOST": "RECENTLY_LOST", "LOST": "LOST"}


def settings_yaml(camera: PinholeCamera, orb: ORBConfig, fps: float = 10.0, baseline: float = 0.08) -> str:
    """An ORB-SLAM3 (settings version 1.0) RGB-D file for a pinhole camera with float-metre depth."""
    return "\n".join(
        [
            "%YAML:1.0",
            'File.version: "1.0"',
            'Camera.type: "PinHole"',
            f"Camera1.fx: {camera.fx:.6f}",
            f"Camera1.fy: {camera.fy:.6f}",
            f"Camera1.cx: {camera.cx:.6f}",
            f"Camera1.cy: {camera.cy:.6f}",
            *[f"Camera1.{k}: 0.0" for k in ("k1", "k2", "p1", "p2")],
            f"Camera.width: {camera.width}",
            f"Camera.height: {camera.height}",
            f"Camera.fps: {int(round(fps))}",
            "Camera.RGB: 1",
            "Stereo.ThDepth: 40.0",
            f"Stereo.b: {baseline:.4f}",
            "RGBD.DepthMapFactor: 1.0",
            f"ORBextractor.nFeatures: {orb.n_features}",
            f"ORBextractor.scaleFactor: {orb.scale_factor}",
            f"ORBextractor.nLevels: {orb.n_levels}",
            f"ORBextractor.iniThFAST: {orb.ini_fast}",
            f"ORBextractor.minThFAST: {orb.min_fast}",
            "Viewer.KeyFrameSize: 0.05",
            "Viewer.KeyFrameLineWidth: 1.0",
            "Viewer.GraphLineWidth: 0.9",
            "Viewer.PointSize: 2.0",
            "Viewer.CameraSize: 0.08",
            "Viewer.CameraLineWidth: 3.0",
            "Viewer.ViewpointX: 0.0",
            "Viewer.ViewpointY: -0.7",
            "Viewer.ViewpointZ: -1.8",
            "Viewer.ViewpointF: 500.0",
            "",
        ]
    )


def _vocabulary(path: str | None) -> str:
    path = path or os.environ.get("PYORBSLAM3_VOCAB")
    if not path or not Path(path).is_file():
        raise ConfigError(
            "ORB-SLAM3 needs a DBoW2 text vocabulary of depth >= 4: build one with "
            "`safenav slam vocab SEQ... --out voc.txt --levels 4` and pass --vocabulary voc.txt "
            "(or set PYORBSLAM3_VOCAB to ORB-SLAM3's ORBvoc.txt)"
        )
    return path


def run_orbslam3(
    sequence: str | Path,
    out: str | Path,
    camera: PinholeCamera,
    vocabulary: str | None = None,
    orb: ORBConfig | None = None,
    max_frames: int | None = None,
) -> dict:
    """Track a TUM folder with ORB-SLAM3; write trajectory.txt, frames.csv, metrics.json; return metrics."""
    try:
        import pyorbslam3
    except ImportError as e:
        raise ConfigError("the orbslam3 backend needs pyorbslam3: pip install -e '.[orbslam3]'") from e
    sequence, out = Path(sequence), Path(out)
    frames = read_sequence(sequence)[:max_frames]
    if not frames:
        raise DataError(f"{sequence} has no RGB-D frames (rgb.txt / depth.txt)")
    voc = _vocabulary(vocabulary)
    with tempfile.TemporaryDirectory() as tmp:
        settings = Path(tmp) / "settings.yaml"
        settings.write_text(settings_yaml(camera, orb or ORBConfig()))
        slam = pyorbslam3.Slam(voc, settings, pyorbslam3.Sensor.RGBD)
        ts, poses, states, tracked = [], [], [], []
        t0 = time.perf_counter()
        for f in frames:
            rgb, depth = f.load(camera.depth_scale)
            r = slam.track_rgbd(np.ascontiguousarray(rgb), depth.astype(np.float32), f.timestamp)
            states.append(STATE_NAMES.get(r.state.name, "NOT_INITIALIZED"))
            tracked.append(int(r.num_tracked_points))
            ts.append(f.timestamp)
            poses.append(np.linalg.inv(np.asarray(r.pose_cw, float)) if r.pose_valid else None)
        elapsed = time.perf_counter() - t0
        slam.shutdown()
    out.mkdir(parents=True, exist_ok=True)
    valid = [i for i, T in enumerate(poses) if T is not None]
    t_est = np.array([ts[i] for i in valid])
    T_est = np.array([poses[i] for i in valid]) if valid else np.zeros((0, 4, 4))
    write_trajectory(out / "trajectory.txt", t_est.tolist(), list(T_est))
    rows = ["timestamp,state,n_tracked"] + [f"{t:.6f},{s},{n}" for t, s, n in zip(ts, states, tracked, strict=True)]
    atomic_write_text(out / "frames.csv", "\n".join(rows) + "\n")
    metrics: dict = {
        "backend": "orbslam3",
        "sequence": str(sequence),
        "frames": len(frames),
        "fps": round(len(frames) / max(elapsed, 1e-9), 2),
        "states": {s: states.count(s) for s in ("NOT_INITIALIZED", "OK", "RECENTLY_LOST", "LOST")},
        "lost_frames": states.count("LOST"),
    }
    # after a loss ORB-SLAM3 starts a new map (its Atlas) in a new frame: ATE is over the OK frames of
    # the first map, and the number of maps is reported
    # a new map begins after a LOST frame, or when it reports NOT_INITIALIZED after having tracked
    resets = [
        i
        for i in range(1, len(states))
        if (states[i - 1] == "LOST" and states[i] != "LOST")
        or (states[i] == "NOT_INITIALIZED" and "OK" in states[:i] and states[i - 1] != "NOT_INITIALIZED")
    ]
    first_map_end = ts[resets[0]] if resets else float("inf")
    metrics["maps"] = 1 + len(resets)
    metrics["first_map_frames"] = int(sum(1 for t in ts if t < first_map_end))
    gt_path = sequence / "groundtruth.txt"
    ok_t = {t for t, st in zip(ts, states, strict=True) if st == "OK"}
    keep = (t_est < first_map_end) & np.array([t in ok_t for t in t_est], bool)  # RECENTLY_LOST poses are guesses
    if gt_path.is_file() and keep.sum() > 2:
        t_gt, T_gt = read_trajectory(gt_path)
        i_est, i_gt = associate(t_est[keep], t_gt)
        est, gt = T_est[keep][i_est], T_gt[i_gt]
        est_start = gt[0] @ np.linalg.inv(est[0]) @ est  # ORB-SLAM3's world is its first camera
        metrics["ate_ok_frames"] = len(est)
        metrics["ate_rmse_m"] = round(ate(est, gt, "se3")["rmse"], 4)
        metrics["ate_origin_rmse_m"] = round(ate(est_start, gt, "none")["rmse"], 4)
    atomic_write_text(out / "metrics.json", json_text(metrics, indent=1, sort_keys=True) + "\n")
    return metrics
