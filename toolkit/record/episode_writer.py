"""Writes one recorded episode: a TUM RGB-D folder plus ``frames.parquet``, ``episode.json`` and the map.

The writer is the navigation loop's observer. Everything goes into a hidden temporary folder that is
renamed to the episode's name only when every file is complete, so a killed recording never leaves a
half-written episode behind (the next run deletes the temporary folder and redoes the episode).

Layout of ``episodes/<episode_id>/``:

* ``rgb/``, ``depth/`` (16-bit PNG, depth x 5000), ``rgb.txt``, ``depth.txt``, ``associations.txt``,
  ``groundtruth.txt`` (camera in the world frame), ``camera.yaml`` -- the TUM RGB-D layout;
* ``estimated.txt``: the stack's camera trajectory (TUM format, map frame; SLAM or ground truth);
* ``estimated_world.txt``: the same poses in the world frame of ``groundtruth.txt`` (the map frame is the
  start base frame, so this composes each pose with the episode's start pose; no alignment is fitted):
  ``evo_ape tum groundtruth.txt estimated_world.txt`` compares them as they are, ``-a`` aligns;
* ``frames.parquet`` (see :mod:`toolkit.record.frames`), ``episode.json`` (episode spec, outcome and the
  trajectory's ATE against ground truth: ``ate`` with ``rmse_m`` SE(3)-aligned, ``origin_rmse_m`` as
  recorded in the world frame, over ``frames`` frames and over the ``ok_frames`` the stack tracked);
* ``navmap.npy`` / ``navmap.png`` / ``navmap.yaml``: the final 2D navigation map (ROS map_server style);
* ``episode.rrd`` when ``rerun: true``.
"""

from __future__ import annotations

import shutil
from dataclasses import asdict
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq

from toolkit.geometry import se2_to_matrix
from toolkit.io import atomic_write, atomic_write_text, confined, json_text
from toolkit.metrics.trajectory import ate
from toolkit.planning.loop import EpisodeOutcome, StepRecord
from toolkit.record.frames import frame_row, to_table
from toolkit.slam.camera import PinholeCamera
from toolkit.slam.tum import SequenceWriter, write_trajectory


def temporary_folder(episodes_dir: Path, episode_id: str) -> Path:
    return confined(episodes_dir, f".partial-{episode_id}")


class EpisodeWriter:
    """Observer of one episode; call :meth:`finish` with its outcome to publish the folder."""

    def __init__(
        self,
        episodes_dir: Path,
        episode,
        camera: PinholeCamera,
        far: float,
        with_slam: bool,
        rerun: bool,
        labeler=None,
    ):
        self.final = confined(episodes_dir, episode.episode_id)
        self.tmp = temporary_folder(episodes_dir, episode.episode_id)
        if self.tmp.exists():
            shutil.rmtree(self.tmp)
        self.tmp.mkdir(parents=True)
        self.episode, self.far, self.with_slam = episode, far, with_slam
        self.tum = SequenceWriter(self.tmp, camera)
        self.rows: list[dict] = []
        self.est: list[np.ndarray] = []
        self.gt: list[np.ndarray] = []
        self.ok: list[bool] = []
        self.stack = None
        self.rerun = rerun
        self.labeler = labeler  # an ExpertLabeler: label columns per frame

    def __call__(self, rec: StepRecord) -> None:
        T_world_camera = np.asarray(rec.info["T_world_camera"], float).reshape(4, 4)
        self.tum.add(rec.t, rec.obs["rgb"], rec.obs["depth"], T_world_camera)
        self.gt.append(T_world_camera)
        self.ok.append(rec.perception.state.value == "OK")
        if self.labeler is not None and rec.step == 0:
            self.labeler.start()  # the env has been reset for this episode
        labels = self.labeler(rec) if self.labeler is not None else None
        self.rows.append(frame_row(rec, self.far, self.with_slam, labels))
        s = rec.stack
        self.est.append(s.T_map_camera(rec.perception))
        self.stack = s

    def _map_points(self) -> np.ndarray | None:
        """Nav-SLAM's 3D map points at the end of the episode, (n, 3) float32 in the map frame (that of
        ``estimated.txt``); None without a Nav-SLAM map (ground-truth pose, ORB-SLAM3)."""
        smap = getattr(getattr(self.stack, "slam", None), "map", None)
        if smap is None or not hasattr(smap, "points"):
            return None
        good = [p.position for p in smap.points.values() if not p.bad]
        return np.asarray(good, np.float32).reshape(-1, 3)

    def trajectory_error(self, world: list[np.ndarray]) -> dict:
        """ATE of the recorded trajectory (world frame) against ground truth, m."""
        est, gt, ok = np.array(world), np.array(self.gt), np.array(self.ok, bool)
        if len(est) < 3:
            return {"rmse_m": None, "origin_rmse_m": None, "ok_rmse_m": None, "frames": len(est), "ok_frames": 0}
        ok_rmse = ate(est[ok], gt[ok], "se3")["rmse"] if ok.sum() >= 3 else None
        return {
            "rmse_m": round(ate(est, gt, "se3")["rmse"], 5),
            "origin_rmse_m": round(ate(est, gt, "none")["rmse"], 5),
            "ok_rmse_m": None if ok_rmse is None else round(ok_rmse, 5),
            "frames": int(len(est)),
            "ok_frames": int(ok.sum()),
        }

    def finish(self, outcome: EpisodeOutcome) -> Path:
        """Write the tables and rename the folder into place; returns the episode folder."""
        self.tum.close()
        ts = [r["timestamp"] for r in self.rows]
        write_trajectory(self.tmp / "estimated.txt", ts, self.est)
        ep = self.episode
        T_world_map = se2_to_matrix(ep.start_position[0], ep.start_position[1], ep.start_yaw)
        world = [T_world_map @ T for T in self.est]
        write_trajectory(
            self.tmp / "estimated_world.txt",
            ts,
            world,
            comment="camera in the world frame of groundtruth.txt: map-frame poses composed with the start pose, "
            "not aligned",
        )
        table = to_table(self.rows)
        atomic_write(self.tmp / "frames.parquet", lambda f: pq.write_table(table, f, compression="zstd"))
        if self.stack is not None and self.stack.navmap is not None:
            self.stack.navmap.save(self.tmp / "navmap")
        points = self._map_points()
        if points is not None:
            atomic_write(self.tmp / "map_points.npy", lambda f: np.save(f, points))
        out = {k: v for k, v in asdict(outcome).items() if k != "seconds"}  # timing is not part of the data
        record = {
            "episode": self.episode.model_dump(mode="json"),
            "outcome": out,
            "frames": len(self.rows),
            "ate": self.trajectory_error(world),
        }
        atomic_write_text(self.tmp / "episode.json", json_text(record, indent=1, sort_keys=True) + "\n")
        if self.rerun:
            from toolkit.record.rerun_log import log_episode

            log_episode(self.tmp, save=self.tmp / "episode.rrd")
        if self.final.exists():
            shutil.rmtree(self.final)
        self.tmp.rename(self.final)
        return self.final
