"""Bundle adjustment in a worker process (``slam.ba.worker: process``), beside tracking, as ORB-SLAM's local
mapping thread runs beside its tracking thread.

At a keyframe the SLAM builds the bundle adjustment as plain arrays (:class:`~toolkit.slam.bundle_adjustment.
BAProblem`), sends it and goes on tracking; the worker solves it in GTSAM (:func:`~toolkit.slam.bundle_adjustment.
solve`) while the next frames are tracked against the map as it was. The result is written into the map at a
fixed point of the sequence, never when it happens to arrive: before the next keyframe is made, before a loop
correction, and before the trajectory or the map is read. So the outcome does not depend on timing (the same
frames give the same trajectory, run after run), and it differs from ``inline`` only in that the frames between
two keyframes track against the map before their keyframe's adjustment, as ORB-SLAM's do.
"""

from __future__ import annotations

from toolkit.slam.bundle_adjustment import BAProblem, BAResult, FactorCache, solve
from toolkit.slam.worker_process import WorkerError, WorkerProcess


class BAWorkerError(WorkerError):
    """The bundle-adjustment worker process failed or exited."""


def _handler():
    factors = FactorCache()  # the worker serves one SLAM: its point and keyframe ids
    return lambda kind, problem: solve(problem, factors)


class BAProcess:
    """Solves :class:`BAProblem` s in a worker process, one at a time, answers in order."""

    def __init__(self):
        self._worker = WorkerProcess(
            _handler, (), frozenset({"solve"}), "bundle-adjustment worker", BAWorkerError, "slam.ba.worker: inline"
        )

    def submit(self, problem: BAProblem) -> None:
        self._worker.send("solve", problem)

    def ready(self) -> bool:
        """Whether the oldest problem not yet answered is solved (:meth:`result` would not wait)."""
        return self._worker.ready()

    def result(self) -> BAResult:
        """The answer to the oldest problem not yet answered (waits for it)."""
        return self._worker.receive()

    def close(self) -> None:
        self._worker.close()
