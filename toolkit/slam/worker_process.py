"""A SLAM stage in a worker process: messages in order, answers in order, failures reported with the worker's
traceback.

Why processes (``slam.navmap.worker``, ``slam.ba.worker``): OctoMap's ray casting, the 2D projection and GTSAM's
optimiser hold Python's GIL (measured: a thread beside ``insertPointCloud`` ran at 2 % of its rate, beside
GTSAM's Levenberg-Marquardt at 10 %), so a thread would not run them beside tracking; a process does.

The worker applies every message in the order sent; the kinds in ``answered`` get one reply each, in order.
A failure in a message that is not answered is kept and reported at the next answered one, so nothing fails
silently. The fork start method: spawn (and forkserver) would re-run the user's main module in the worker,
which a script without a ``__main__`` guard does not survive; the workers only touch numpy, GTSAM and the octree.
"""

from __future__ import annotations

import multiprocessing as mp
import queue
import traceback
import weakref
from collections.abc import Callable

from toolkit.errors import SafeNavError


class WorkerError(SafeNavError):
    """A SLAM worker process failed or exited."""


def _serve(make_handler: Callable, args: tuple, answered: frozenset, inbox, outbox) -> None:
    handler = make_handler(*args)
    failure: str | None = None
    while True:
        kind, payload = inbox.get()
        if kind == "close":
            return
        try:
            if failure is not None:
                raise WorkerError(failure)
            value = handler(kind, payload)
            if kind in answered:
                outbox.put(("ok", value))
        except Exception:  # noqa: BLE001 (reported to the SLAM at its next answered message, with the traceback)
            failure = failure or traceback.format_exc()
            if kind in answered:
                outbox.put(("error", failure))


class WorkerProcess:
    """``make_handler(*args)`` built in a forked process; :meth:`send` and :meth:`receive` talk to it.

    ``error`` is the exception class raised here for the worker's failures, ``inline_hint`` the setting that
    runs the stage in this process instead (named in the error, to see the failure where it happens)."""

    def __init__(
        self,
        make_handler: Callable,
        args: tuple,
        answered: frozenset[str],
        name: str,
        error: type[SafeNavError] = WorkerError,
        inline_hint: str = "",
    ):
        ctx = mp.get_context("fork")
        self._inbox, self._outbox = ctx.Queue(), ctx.Queue()
        self._error, self._hint, self._name = error, inline_hint, name
        self._proc = ctx.Process(
            target=_serve, args=(make_handler, args, answered, self._inbox, self._outbox), daemon=True, name=name
        )
        self._proc.start()
        self._arrived: list = []  # answers taken off the queue by :meth:`ready`, not yet received
        self._finalizer = weakref.finalize(self, _stop, self._proc, self._inbox)

    def send(self, kind: str, payload) -> None:
        """Queue a message (not waited for)."""
        self.check_alive()
        self._inbox.put((kind, payload))

    def ready(self) -> bool:
        """Whether the next answer has arrived (:meth:`receive` would not wait); never waits."""
        if not self._arrived:
            try:
                self._arrived.append(self._outbox.get_nowait())
            except queue.Empty:
                return False
        return True

    def receive(self):
        """The next answer, waiting for it (and for every message sent before the one it answers)."""
        while not self._arrived:
            try:
                self._arrived.append(self._outbox.get(timeout=5.0))
            except queue.Empty:  # check the worker is alive, then keep waiting
                self.check_alive()
        status, value = self._arrived.pop(0)
        if status == "error":
            raise self._error(f"the {self._name} failed:\n{value}")
        return value

    def ask(self, kind: str, payload):
        """Send a message of an answered kind and wait for its answer."""
        self.send(kind, payload)
        return self.receive()

    def check_alive(self) -> None:
        if not self._proc.is_alive():
            raise self._error(
                f"the {self._name} process exited (code {self._proc.exitcode}); "
                f"run with {self._hint} to see the error in this process"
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
