"""ORB-SLAM3 (through the optional ``pyorbslam3`` bindings, GPL-3.0) as a peer of Nav-SLAM.

``safenav slam SEQ --backend orbslam3 --out DIR`` tracks a TUM RGB-D folder with ORB-SLAM3's RGB-D
mode, using the same camera, ORB settings (1000 features, 8 levels x 1.2, FAST 20/7) and a DBoW2
text vocabulary, and writes the same trajectory and metrics files as Nav-SLAM (ATE after SE(3)
alignment and in the start frame, tracking states), so ``safenav bench slam`` can put the two side
by side. ORB-SLAM3 needs a vocabulary of depth >= 4 (``safenav slam vocab ... --levels 4``, or the
original ``ORBvoc.txt``): pass it with ``--vocabulary`` or ``PYORBSLAM3_VOCAB``.
"""

from __future__ import annotations

import atexit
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


SHIPPED_VOCABULARY = Path(__file__).resolve().parents[1] / "assets" / "vocab" / "orbvoc_k10_l4.txt.gz"


def _shipped_vocabulary() -> str | None:
    """The toolkit's depth-4 vocabulary, unpacked once into ``$XDG_CACHE_HOME/safenav`` (ORB-SLAM3 reads text)."""
    if not SHIPPED_VOCABULARY.is_file():
        return None
    import gzip

    from toolkit.io import atomic_write_bytes, sha256_file

    cache = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "safenav"
    target = cache / f"orbvoc_k10_l4-{sha256_file(SHIPPED_VOCABULARY)[:12]}.txt"
    if not target.is_file():
        cache.mkdir(parents=True, exist_ok=True)
        atomic_write_bytes(target, gzip.decompress(SHIPPED_VOCABULARY.read_bytes()))
    return str(target)


def _vocabulary(path: str | None) -> str:
    path = path or os.environ.get("PYORBSLAM3_VOCAB") or _shipped_vocabulary()
    if not path or not Path(path).is_file():
        raise ConfigError(
            f"ORB-SLAM3 needs a DBoW2 text vocabulary of depth >= 4 ({path or 'none given'} is not a file): build "
            "one with `safenav slam vocab SEQ... --out voc.txt --levels 4` and pass it (--vocabulary, or "
            "stack.slam.orbslam3_vocabulary), or set PYORBSLAM3_VOCAB to ORB-SLAM3's ORBvoc.txt"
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
    if gt_path.is_file() and len(t_est):
        # as Nav-SLAM reports them: every map's OK frames aligned on their own, with their counts
        t_gt, T_gt = read_trajectory(gt_path)
        segment = np.searchsorted(np.array([ts[i] for i in resets]), t_est, side="right")
        ok = np.array([t in ok_t for t in t_est], bool)
        metrics["ate_frames"] = int(len(t_est))  # frames with a pose (RECENTLY_LOST guesses included)
        per_map = {}
        for m in sorted(set(segment[ok].tolist())):
            sel = ok & (segment == m)
            i_est, i_gt = associate(t_est[sel], t_gt)
            rmse = round(ate(T_est[sel][i_est], T_gt[i_gt], "se3")["rmse"], 4) if len(i_est) > 2 else None
            per_map[str(m)] = {"rmse_m": rmse, "frames": int(len(i_est))}
        metrics["ate_ok_per_map"] = per_map
    atomic_write_text(out / "metrics.json", json_text(metrics, indent=1, sort_keys=True) + "\n")
    return metrics


_SYSTEMS: dict[tuple[str, str], object] = {}  # one ORB-SLAM3 per vocabulary and settings in a process


def _system(vocabulary: str, settings: str):
    """An ORB-SLAM3 RGB-D system (loading the vocabulary takes seconds: kept for the process, reset per use)."""
    import pyorbslam3

    key = (vocabulary, settings)
    if key not in _SYSTEMS:
        with tempfile.TemporaryDirectory() as tmp:
            path = Path(tmp) / "settings.yaml"
            path.write_text(settings)
            _SYSTEMS[key] = pyorbslam3.Slam(vocabulary, path, pyorbslam3.Sensor.RGBD)
        atexit.register(_SYSTEMS[key].shutdown)  # its threads must stop before the interpreter does
    return _SYSTEMS[key]


class OrbSlam3Tracker:
    """ORB-SLAM3 (RGB-D) behind Nav-SLAM's tracking interface, for the navigation loop
    (``stack.slam.backend: orbslam3``): ``track`` returns a :class:`~toolkit.slam.system.TrackResult` with its
    tracking state and its camera pose in the map frame (ORB-SLAM3's world is the camera at its
    initialisation, anchored at ``T_world_camera0`` there), the frame's ORB features from the toolkit's
    extractor (N_track and o_fpm are the same for both backends), and a nav map of the tracked depth frames
    at its poses (every ``orbslam3_map_every``-th, the same OctoMap projection). Until it initialises and
    while it is lost the last pose is repeated. After a loss ORB-SLAM3 starts a new map in a new frame;
    the navigation loop ends the episode at LOST (the paper's tracking failure) before that matters.
    """

    def __init__(self, camera: PinholeCamera, cfg, T_world_camera0: np.ndarray):
        from toolkit.slam.features import ORBExtractor
        from toolkit.slam.navmap import NavMap

        try:
            import pyorbslam3  # noqa: F401
        except ImportError as e:
            raise ConfigError("stack.slam.backend: orbslam3 needs pyorbslam3: pip install -e '.[orbslam3]'") from e
        self.camera, self.cfg = camera, cfg
        self.T0 = np.asarray(T_world_camera0, float)
        self.extractor = ORBExtractor.from_config(cfg.orb)
        self.navmap = NavMap(cfg.navmap, self.T0) if cfg.navmap.enabled else None
        self.slam = _system(_vocabulary(cfg.orbslam3_vocabulary), settings_yaml(camera, cfg.orb))
        self.slam.reset()  # a new episode: a new map
        self._T_anchor: np.ndarray | None = None  # T_world_orbworld, fixed at initialisation
        self._last = self.T0.copy()
        self._tracked = 0

    def track(self, rgb: np.ndarray, depth: np.ndarray, t: float, T_prior: np.ndarray | None = None):
        """Track one frame (``T_prior`` is not used: ORB-SLAM3 has its own motion model)."""
        import cv2

        from toolkit.slam.navmap import DepthFrame
        from toolkit.slam.system import TrackingState, TrackResult

        d = np.ascontiguousarray(depth, np.float32)
        r = self.slam.track_rgbd(np.ascontiguousarray(rgb), d, float(t))
        state = TrackingState(STATE_NAMES.get(r.state.name, "NOT_INITIALIZED"))
        feats = self.extractor.detect(cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY), d)
        if r.pose_valid and state == TrackingState.OK:
            T_orb = np.linalg.inv(np.asarray(r.pose_cw, float))  # camera in ORB-SLAM3's world
            if self._T_anchor is None:
                self._T_anchor = self._last @ np.linalg.inv(T_orb)  # its world starts where the camera is now
            self._last = self._T_anchor @ T_orb
            if self.navmap is not None and self._tracked % self.cfg.orbslam3_map_every == 0:
                self.navmap.insert(DepthFrame(self._last, self.camera.depth_cloud(d, self.cfg.navmap.pixel_stride)))
            self._tracked += 1
        return TrackResult(state, self._last.copy(), len(feats), int(r.num_tracked_points), float(t), features=feats)
