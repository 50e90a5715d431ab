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
