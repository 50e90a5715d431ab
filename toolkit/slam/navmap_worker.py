"""The navigation map in a worker process (``slam.navmap.worker: process``), off the tracking path.

The nav map is a sink of the SLAM: keyframe clouds at their poses go in, nothing the tracker uses comes back,
so the SLAM sends each keyframe and goes on (:mod:`toolkit.slam.worker_process` for why a process). Reading
``grid`` waits for every keyframe sent before it, in order: the map read is the one the inline map would hold
at that moment, whatever the timing (deterministic by construction; `tests/test_slam_units.py` compares both).

Each keyframe's cloud crosses once (the worker keeps it by keyframe id); a rebuild after a loop closure
sends only the corrected poses.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from toolkit.slam.config import NavMapConfig
from toolkit.slam.navmap import DepthFrame, NavMap, moved_since_insert
from toolkit.slam.worker_process import WorkerError, WorkerProcess


class NavMapWorkerError(WorkerError):
    """The nav-map worker process failed or exited."""


class _Handler:
    """The worker's side: the nav map and the clouds it has been sent."""

    def __init__(self, cfg: dict, T_world_camera0: np.ndarray):
        self.navmap = NavMap(NavMapConfig(**cfg), T_world_camera0)
        self.clouds: dict[int, np.ndarray] = {}

    def __call__(self, kind: str, payload):
        if kind == "insert":
            kf_id, T_wc, cloud = payload
            if kf_id is not None:
                self.clouds[kf_id] = cloud
            self.navmap.insert(_Posed(kf_id, T_wc, cloud))
        elif kind == "rebuild":
            for kf_id, _, cloud in payload:
                if cloud is not None:
                    self.clouds[kf_id] = cloud
            self.navmap.rebuild([_Posed(k, T, self.clouds[k]) for k, T, _ in payload], force=True)
        elif kind == "grid":
            return self.navmap.grid
        elif kind == "save":
            self.navmap.save(payload)
        return None


class _Posed(DepthFrame):
    """A keyframe as the nav map reads it: id, pose, depth cloud."""

    def __init__(self, kf_id: int | None, T_wc: np.ndarray, depth_cloud: np.ndarray):
        super().__init__(T_wc, depth_cloud)
        if kf_id is not None:
            self.id = kf_id


class NavMapProcess:
    """:class:`~toolkit.slam.navmap.NavMap`'s interface (insert, rebuild, grid, save) over a worker process."""

    def __init__(self, cfg: NavMapConfig, T_world_camera0: np.ndarray):
        self.cfg = cfg
        local = NavMap(cfg, T_world_camera0)  # the frame the worker's map is in (origin, floor, band): no rays
        self.origin, self.floor_z, self.band = local.origin, local.floor_z, local.band
        self._worker = WorkerProcess(
            _Handler,
            (cfg.model_dump(), np.asarray(T_world_camera0, float)),
            frozenset({"grid", "save"}),
            "nav-map worker",
            NavMapWorkerError,
            "slam.navmap.worker: inline",
        )
        self._inserted_at: dict[int, np.ndarray] = {}
        self._sent: set[int] = set()
        self._grid: np.ndarray | None = None  # the last grid read, valid until something is sent

    # ---- writes: sent, not waited for ------------------------------------------------------------------
    def insert(self, kf) -> None:
        kf_id = getattr(kf, "id", None)
        if kf_id is not None:
            self._inserted_at[kf_id] = kf.T_wc.copy()
            self._sent.add(kf_id)
        self._send("insert", (kf_id, kf.T_wc.copy(), np.asarray(kf.depth_cloud)))

    def rebuild(self, keyframes) -> bool:
        """As :meth:`NavMap.rebuild`: re-insert all at their corrected poses unless none moved by half a cell."""
        keyframes = list(keyframes)
        if not moved_since_insert(self._inserted_at, keyframes, self.cfg):
            return False
        payload = []
        for kf in keyframes:
            cloud = None if kf.id in self._sent else np.asarray(kf.depth_cloud)
            payload.append((kf.id, kf.T_wc.copy(), cloud))
            self._sent.add(kf.id)
        self._inserted_at = {kf.id: kf.T_wc.copy() for kf in keyframes}
        self._send("rebuild", payload)
        return True

    def _send(self, kind: str, payload) -> None:
        self._grid = None
        self._worker.send(kind, payload)

    # ---- reads: wait for everything sent before ----------------------------------------------------------
    @property
    def grid(self) -> np.ndarray:
        if self._grid is None:
            self._grid = self._ask("grid", None)
        return self._grid

    def save(self, stem: str | Path) -> None:
        self._ask("save", str(stem))

    def _ask(self, kind: str, payload):
        self._grid = None
        return self._worker.ask(kind, payload)

    def close(self) -> None:
        """Stop the worker (also done when this object is collected and at exit)."""
        self._worker.close()
