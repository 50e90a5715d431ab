"""The navigation map in a worker process (``slam.navmap.worker: process``), off the tracking path.

OctoMap's ray casting and the 2D projection hold Python's GIL (measured: a thread beside
``insertPointCloud`` ran at 2 % of its rate, beside GTSAM's optimiser at 10 %), so a thread would not run
them beside tracking; a process does. The nav map is a sink of the SLAM: keyframe clouds at their poses go
in, nothing the tracker uses comes back, so the SLAM sends each keyframe and goes on. Reading ``grid``
waits for every keyframe sent before it, in order: the map read is the one the inline map would hold at
that moment, whatever the timing (deterministic by construction; `tests/test_slam_units.py` compares both).

Each keyframe's cloud crosses once (the worker keeps it by keyframe id); a rebuild after a loop closure
sends only the corrected poses.
"""

from __future__ import annotations

import multiprocessing as mp
import queue
import traceback
import weakref
from pathlib import Path

import numpy as np

from toolkit.errors import SafeNavError
from toolkit.slam.config import NavMapConfig
from toolkit.slam.navmap import DepthFrame, NavMap, moved_since_insert


class NavMapWorkerError(SafeNavError):
    """The nav-map worker process failed or exited."""


def _serve(cfg: dict, T_world_camera0: np.ndarray, inbox, outbox) -> None:
    """The worker's loop: apply messages in order; answer the ones that ask."""
    navmap = NavMap(NavMapConfig(**cfg), T_world_camera0)
    clouds: dict[int, np.ndarray] = {}
    failure: str | None = None
    while True:
        kind, payload = inbox.get()
        try:
            if kind == "close":
                return
            if failure is not None:
                raise NavMapWorkerError(failure)
            if kind == "insert":
                kf_id, T_wc, cloud = payload
                if kf_id is not None:
                    clouds[kf_id] = cloud
                navmap.insert(_Posed(kf_id, T_wc, cloud))
            elif kind == "rebuild":
                for kf_id, _, cloud in payload:
                    if cloud is not None:
                        clouds[kf_id] = cloud
                navmap.rebuild([_Posed(k, T, clouds[k]) for k, T, _ in payload], force=True)
            elif kind == "grid":
                outbox.put(("ok", navmap.grid))
            elif kind == "save":
                navmap.save(payload)
                outbox.put(("ok", None))
        except Exception:  # noqa: BLE001 (reported to the SLAM at its next read, with the worker's traceback)
            failure = failure or traceback.format_exc()
            if kind in ("grid", "save"):
                outbox.put(("error", failure))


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
        # fork: spawn (and forkserver) would re-run the user's main module in the worker, which a script
        # without a __main__ guard does not survive; the worker only touches numpy and the octree
        ctx = mp.get_context("fork")
        self._inbox, self._outbox = ctx.Queue(), ctx.Queue()
        self._proc = ctx.Process(
            target=_serve,
            args=(cfg.model_dump(), np.asarray(T_world_camera0, float), self._inbox, self._outbox),
            daemon=True,
            name="navmap-worker",
        )
        self._proc.start()
        self._finalizer = weakref.finalize(self, _stop, self._proc, self._inbox)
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
        self._check_alive()
        self._grid = None
        self._inbox.put((kind, payload))

    # ---- reads: wait for everything sent before ----------------------------------------------------------
    @property
    def grid(self) -> np.ndarray:
        if self._grid is None:
            self._grid = self._ask("grid", None)
        return self._grid

    def save(self, stem: str | Path) -> None:
        self._ask("save", str(stem))

    def _ask(self, kind: str, payload):
        self._send(kind, payload)
        while True:
            try:
                status, value = self._outbox.get(timeout=5.0)
                break
            except queue.Empty:  # check the worker is alive, then keep waiting
                self._check_alive()
        if status == "error":
            raise NavMapWorkerError(f"the nav-map worker failed:\n{value}")
        return value

    def _check_alive(self) -> None:
        if not self._proc.is_alive():
            raise NavMapWorkerError(
                f"the nav-map worker process exited (code {self._proc.exitcode}); "
                "run with slam.navmap.worker: inline to see the error in this process"
            )

    def close(self) -> None:
        """Stop the worker (also done when this object is collected and at exit)."""
        self._finalizer()


def _stop(proc, inbox) -> None:
    if proc.is_alive():
        try:
            inbox.put(("close", None))
            proc.join(timeout=5.0)
        finally:
            if proc.is_alive():
                proc.terminate()
