"""Run independent jobs on local worker processes or as Ray tasks, with one callback per finished job.

Jobs are ``(args tuple)`` for a top-level function (picklable, importable by a fresh interpreter).
``workers == 1`` runs them in this process (easy to debug and to kill); local workers are spawned
interpreters (no renderer state is inherited); ``executor="ray"`` submits the same function as Ray
tasks to ``ray_address`` (or a local Ray started here).
"""

from __future__ import annotations

import multiprocessing as mp
import os
import threading
import time
from collections.abc import Callable, Sequence
from typing import Any

from toolkit.errors import ConfigError

PARENT_POLL_S = 0.5


def exit_with_parent(parent_pid: int, workers_lock: str | None = None) -> None:
    """Pool-worker initialiser: exit as soon as the parent is gone (killed by SIGKILL or the OOM killer, a
    dead terminal), instead of finishing the job and publishing results nobody collects; hold the run's
    workers lock (:mod:`toolkit.runlock`) so that a rerun waits until this process is gone.

    Not ``PR_SET_PDEATHSIG``: it fires when the parent *thread* ends, and the pool starts replacement
    workers from its handler thread, whose end at shutdown then killed idle workers while they held the
    task queue's lock, deadlocking the pool's finaliser (seen in 2 of 4 recordings)."""
    if workers_lock is not None:
        from toolkit.runlock import hold_shared

        hold_shared(workers_lock)

    def watch() -> None:
        while os.getppid() == parent_pid:
            time.sleep(PARENT_POLL_S)
        os._exit(3)

    threading.Thread(target=watch, name="exit-with-parent", daemon=True).start()
    _start_watchdog(parent_pid)


# A process, not a thread, because a thread needs the GIL: a worker inside a long native call that holds it
# (a renderer's first frames compiling shaders, a scene loading) outlived its killed parent by over 10 s.
_WATCHDOG = """
import os, sys, time
parent, worker = int(sys.argv[1]), int(sys.argv[2])
def stat():
    with open(f"/proc/{worker}/stat") as f:
        fields = f.read().rsplit(")", 1)[1].split()
    return int(fields[1]), fields[19]  # ppid, start time
try:
    born = stat()[1]
    while True:
        ppid, started = stat()
        if started != born:
            break  # the worker is gone and its pid taken by another process
        if ppid != parent:
            os.kill(worker, 9)
            break
        time.sleep(float(sys.argv[3]))
except (OSError, ValueError, IndexError):
    pass  # the worker has exited
"""


def _start_watchdog(parent_pid: int) -> None:
    """Start a tiny process that SIGKILLs this worker once ``parent_pid`` is no longer its parent (Linux:
    it reads /proc; elsewhere only the watching thread runs)."""
    import subprocess
    import sys

    if not os.path.exists(f"/proc/{os.getpid()}/stat"):
        return
    subprocess.Popen(
        [sys.executable, "-S", "-I", "-c", _WATCHDOG, str(parent_pid), str(os.getpid()), str(PARENT_POLL_S)],
        stdin=subprocess.DEVNULL,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )


def run_jobs(
    fn: Callable[..., Any],
    jobs: Sequence[tuple],
    on_done: Callable[[Any], None],
    workers: int = 1,
    executor: str = "local",
    ray_address: str | None = None,
    workers_lock: str | os.PathLike | None = None,
) -> None:
    """Run ``fn(*args)`` for every job and call ``on_done`` with each result (local workers: in the order
    of ``jobs``; Ray: as they finish).

    ``workers_lock``: the run's :func:`toolkit.runlock.run_lock` path, held shared by every local worker."""
    if not jobs:
        return
    if executor == "ray":
        try:
            import ray
        except ImportError as e:
            raise ConfigError("executor 'ray' needs Ray: pip install -e '.[ray]'") from e
        if not ray.is_initialized():
            ray.init(address=ray_address, num_cpus=None if ray_address else workers, log_to_driver=False)
        task = ray.remote(num_cpus=1)(fn)
        refs = [task.remote(*args) for args in jobs]
        while refs:
            ready, refs = ray.wait(refs, num_returns=1)
            on_done(ray.get(ready[0]))
        return
    if workers == 1:
        for args in jobs:
            on_done(fn(*args))
        return
    ctx = mp.get_context("spawn")
    pool = ctx.Pool(
        workers,
        initializer=exit_with_parent,
        initargs=(os.getpid(), None if workers_lock is None else str(workers_lock)),
        maxtasksperchild=1,
    )
    try:
        pending = [pool.apply_async(fn, args) for args in jobs]
        for res in pending:
            on_done(res.get())
        pool.close()  # let idle workers exit by themselves: a SIGTERM makes native libraries dump stacks
    except BaseException:
        pool.terminate()
        raise
    finally:
        pool.join()
