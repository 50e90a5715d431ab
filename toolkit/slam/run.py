"""Run Nav-SLAM on a TUM RGB-D folder and write its outputs (``safenav slam SEQUENCE_DIR --out DIR``).

Outputs: ``trajectory.txt`` (every frame, TUM), ``keyframes.txt`` (TUM), ``frames.csv`` (timestamp,
state, features, inliers per frame), ``navmap.{npy,png,yaml,bt}``, ``colmap/`` (keyframes and map points
as a COLMAP model), and ``metrics.json`` with
``ate_rmse_m`` (SE(3)-aligned), ``ate_origin_rmse_m`` (both in their first frame), ``rpe_*``, ``fps``,
``frames``, ``lost_frames``, ``keyframes``, ``loop_closures`` and the time per stage.
"""

from __future__ import annotations

import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

from toolkit.io import atomic_write_text, json_text
from toolkit.metrics.trajectory import associate, ate, rpe
from toolkit.progress import progress
from toolkit.slam.camera import PinholeCamera
from toolkit.slam.config import SlamConfig
from toolkit.slam.system import NavSLAM, TrackingState
from toolkit.slam.tum import read_sequence, read_trajectory, write_trajectory


def load_camera(sequence: Path, camera: str | None) -> PinholeCamera:
    if camera is None or camera == "auto":
        return PinholeCamera.from_yaml(sequence / "camera.yaml")
    if Path(camera).is_file():
        return PinholeCamera.from_file(camera)
    return PinholeCamera.preset(camera)


def run_slam(
    sequence: str | Path,
    out: str | Path,
    config: SlamConfig | None = None,
    camera: str | None = None,
    max_frames: int | None = None,
    start_at_groundtruth: bool = True,
    read_ahead: bool = True,
) -> dict:
    """Track every frame of ``sequence``; write outputs to ``out``; return the metrics. ``read_ahead``: read
    the next frame's images and extract its ORB features in a thread while this one is tracked (the same
    results; False: everything in one thread, as ``bench slam --workers inline`` measures)."""
    sequence, out = Path(sequence), Path(out)
    cam = load_camera(sequence, camera)
    frames = read_sequence(sequence)[:max_frames]
    gt_path = sequence / "groundtruth.txt"
    t_gt, T_gt = read_trajectory(gt_path) if gt_path.is_file() else (np.zeros(0), np.zeros((0, 4, 4)))
    gt_at: dict[int, np.ndarray] = {}  # frame index -> ground-truth pose (start_at_groundtruth)
    if start_at_groundtruth and len(t_gt) and frames:
        i_est, i_gt = associate(np.array([f.timestamp for f in frames]), t_gt, max_dt=0.02)
        gt_at = {int(i): T_gt[j] for i, j in zip(i_est, i_gt, strict=True)}
    slam = NavSLAM(cam, config or SlamConfig(), T_world_camera0=gt_at.get(0))
    try:
        return _track_and_write(slam, sequence, out, cam, frames, gt_at, t_gt, T_gt, read_ahead)
    finally:
        slam.close()


def _track_and_write(
    slam: NavSLAM, sequence: Path, out: Path, cam: PinholeCamera, frames, gt_at, t_gt, T_gt, read_ahead: bool
) -> dict:
    t0 = time.perf_counter()
    with progress() as bar, ThreadPoolExecutor(1, thread_name_prefix="slam-reader") as reader:
        task = bar.add_task(f"slam {sequence.name}", total=len(frames))

        def read(k: int):
            """Frame k's images and ORB features; with ``read_ahead`` in the reader thread while frame k - 1 is
            tracked (PNG decoding and OpenCV's ORB release the GIL): the same work, overlapped."""
            rgb, depth = frames[k].load(cam.depth_scale)
            return rgb, depth, slam.prepare(rgb, depth, frames[k].timestamp)

        ahead = reader.submit(read, 0) if frames and read_ahead else None
        for k, f in enumerate(frames):
            rgb, depth, prepared = ahead.result() if read_ahead else read(k)
            if read_ahead and k + 1 < len(frames):
                ahead = reader.submit(read, k + 1)
            if slam.state == TrackingState.NOT_INITIALIZED and k in gt_at:
                slam.T0 = gt_at[k]  # the map is anchored at the frame that initialises it
            slam.track(rgb, depth, f.timestamp, prepared=prepared)
            bar.advance(task)
    slam.sync_mapping()  # a bundle adjustment in a worker process counts until it is in the map
    if slam.navmap is not None:
        _ = slam.navmap.grid  # a nav map in a worker process counts until its last keyframe is in
    elapsed = time.perf_counter() - t0
    out.mkdir(parents=True, exist_ok=True)
    t, T, states = slam.trajectory()
    write_trajectory(out / "trajectory.txt", t, T)
    kfs = sorted(slam.map.keyframes.values(), key=lambda k: k.timestamp)
    write_trajectory(out / "keyframes.txt", [k.timestamp for k in kfs], [k.T_wc for k in kfs])
    rows = ["timestamp,state,n_features,n_inliers"]
    rows += [f"{f.timestamp:.6f},{f.state.value},{f.n_features},{f.n_inliers}" for f in slam.frames]
    atomic_write_text(out / "frames.csv", "\n".join(rows) + "\n")
    if slam.navmap is not None:
        slam.navmap.save(out / "navmap")
    from toolkit.slam.colmap_export import export_colmap

    export_colmap(slam.map, slam.camera, out / "colmap", {round(f.timestamp, 6): f.rgb_path for f in frames}, sequence)
    n = max(len(frames), 1)
    metrics = {
        "sequence": str(sequence),
        "frames": len(frames),
        "fps": round(len(frames) / max(elapsed, 1e-9), 2),
        "keyframes": len(slam.map.keyframes),
        "culled_keyframes": slam.culled_keyframes,
        "map_points": len(slam.map.points),
        "loop_closures": slam.loop_closures,
        "loop_verifications": slam.loop_closer.verifications if slam.loop_closer is not None else 0,
        "loop_gated": slam.loop_closer.gated if slam.loop_closer is not None else 0,
        "maps": {"started": slam.maps_started, "merged": slam.maps_merged},
        "local_ba": {"runs": slam.ba_runs, "stalled": slam.ba_stalled, "deferred": slam.ba_deferred},
        "states": {s.value: sum(1 for x in states if x == s) for s in TrackingState},
        "lost_frames": sum(1 for x in states if x == TrackingState.LOST),
        "ms_per_frame": {k: round(v / n * 1000, 2) for k, v in slam.timings.items()},
        "navmap_worker": slam.cfg.navmap.worker,  # process: `navmap` counts only handing keyframes over
        # process / async: `local_ba` counts building the problems (async: and writing them in), `ba_wait` the waits
        "ba_worker": slam.cfg.ba.worker,
        "ba_window": slam.cfg.ba.window,
        "read_ahead": read_ahead,  # True: `orb` counts the reader thread's time (beside tracking, not in its path)
        **_quarters(slam.frame_seconds),
    }
    if len(t_gt):
        i_est, i_gt = associate(t, t_gt)
        # frames before initialisation have no pose: they are counted in `states`, never scored
        posed = np.array([states[i] != TrackingState.NOT_INITIALIZED for i in i_est], bool)
        i_est, i_gt = i_est[posed], i_gt[posed]
        ok = np.array([states[i] == TrackingState.OK for i in i_est], bool)
        est, gt = T[i_est], T_gt[i_gt]
        maps = np.array([slam.frames[i].map_id for i in i_est], int)

        def _ate(mask: np.ndarray, mode: str) -> float | None:
            return round(ate(est[mask], gt[mask], mode)["rmse"], 4) if mask.sum() > 2 else None

        every = np.ones(len(est), bool)
        metrics.update(
            {
                "ate_rmse_m": _ate(every, "se3"),
                "ate_origin_rmse_m": _ate(every, "origin"),
                "ate_frames": int(len(est)),
                "ate_ok_frames_rmse_m": _ate(ok, "se3"),
                "ate_ok_frames": int(ok.sum()),
                **({f"rpe_{k}": round(v, 4) for k, v in rpe(est, gt).items() if k != "n"} if len(est) > 2 else {}),
                # per map the frames were tracked in (a new map after a loss sits where the prediction put
                # it until a loop merges it): each aligned on its own, with its frame count
                "ate_ok_per_map": {
                    str(mid): {"rmse_m": _ate(ok & (maps == mid), "se3"), "frames": int((ok & (maps == mid)).sum())}
                    for mid in sorted(set(maps[ok].tolist()))
                },
                "max_error_while_ok_m": round(float(np.max(np.linalg.norm((est[ok] - gt[ok])[:, :3, 3], axis=1))), 4)
                if ok.any()
                else None,
            }
        )
    atomic_write_text(out / "metrics.json", json_text(metrics, indent=1, sort_keys=True) + "\n")
    return metrics


def _quarters(seconds: list[float]) -> dict:
    """Mean ms per frame in each quarter of the sequence, and the last quarter's over the first (flat in map
    size: about 1)."""
    if len(seconds) < 8:
        return {}
    q = [float(np.mean(c)) * 1000 for c in np.array_split(np.asarray(seconds), 4)]
    return {"ms_per_frame_quarters": [round(v, 2) for v in q], "last_over_first_quarter": round(q[3] / q[0], 3)}
