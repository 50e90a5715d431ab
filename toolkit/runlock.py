"""One run per output folder, and nothing left behind by a run that was killed.

``safenav generate / record / eval / train`` hold ``OUT/.safenav.lock`` while they write ``OUT``:

* the **owner lock** is an exclusive ``flock`` of that file, taken by the main process. The kernel drops
  it when the process dies however it dies (SIGKILL, the OOM killer), so a lock is never stale; the file
  holds the owner's pid, command and start time for the error a second run gets;
* the **workers lock** (``OUT/.safenav.workers.lock``) is held *shared* by every local worker process of
  the run (:func:`toolkit.parallel.run_jobs`). A new run takes it exclusively before it touches
  anything: it waits there until the last worker of a killed run has exited, so it can never race a
  worker that is still publishing a result (the ``OSError: Directory not empty`` of a rerun started at
  once);
* then the temporaries of interrupted atomic writes (``.NAME.tmp-*``, :mod:`toolkit.io`) are deleted.

Workers exit within half a second of their parent (:mod:`toolkit.parallel`), so the wait is short.
"""

from __future__ import annotations

import fcntl
import json
import os
import socket
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from toolkit.errors import ConfigError

LOCK_NAME = ".safenav.lock"
WORKERS_LOCK_NAME = ".safenav.workers.lock"
TEMP_GLOB = ".*.tmp-*"
WORKERS_WAIT_S = 30.0


def _owner(path: Path) -> dict:
    try:
        owner = json.loads(path.read_text(encoding="utf-8"))
        return owner if isinstance(owner, dict) else {}
    except (OSError, ValueError):
        return {}


def _try_flock(fd: int, how: int) -> bool:
    try:
        fcntl.flock(fd, how | fcntl.LOCK_NB)
        return True
    except BlockingIOError:
        return False


def hold_shared(workers_lock: str | os.PathLike) -> int:
    """Worker side: take the workers lock shared for the life of this process (returns the fd, kept open)."""
    fd = os.open(workers_lock, os.O_RDWR | os.O_CREAT, 0o644)
    fcntl.flock(fd, fcntl.LOCK_SH)
    return fd


def _wait_for_workers(path: Path, wait_s: float) -> None:
    """Block until no worker of an earlier run holds the workers lock (they exit with their parent)."""
    fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        deadline = time.monotonic() + wait_s
        while not _try_flock(fd, fcntl.LOCK_EX):
            if time.monotonic() > deadline:
                raise ConfigError(
                    f"worker processes of an earlier run still hold {path} after {wait_s:.0f} s: find them with "
                    f"`fuser {path}` and stop them, then rerun"
                )
            time.sleep(0.05)
        fcntl.flock(fd, fcntl.LOCK_UN)  # this run's own workers take it shared
    finally:
        os.close(fd)


def remove_temporaries(folder: Path) -> list[Path]:
    """Delete the temporary files that interrupted atomic writes left under ``folder``."""
    removed = []
    for p in folder.rglob(TEMP_GLOB):
        if p.is_file() and not p.is_symlink():
            p.unlink(missing_ok=True)
            removed.append(p)
    return removed


@contextmanager
def run_lock(folder: str | os.PathLike, command: str, wait_s: float = WORKERS_WAIT_S) -> Iterator[Path]:
    """Own ``folder`` for one run of ``command``; yields the workers-lock path for :func:`run_jobs`.

    A second run on the same folder gets a :class:`ConfigError` naming the owner; a run after a killed
    one waits for that run's workers, then removes its temporary files."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)  # an OSError here gets the CLI's one-line explanation
    path = folder / LOCK_NAME
    fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        if not _try_flock(fd, fcntl.LOCK_EX):
            o = _owner(path)
            raise ConfigError(
                f"{folder} is being written by another run (`safenav {o.get('command', '?')}`, pid "
                f"{o.get('pid', '?')} on {o.get('host', '?')}, started {o.get('started', '?')}): wait for it to "
                "finish, or stop it and rerun (the rerun resumes it)"
            )
        owner = {
            "pid": os.getpid(),
            "host": socket.gethostname(),
            "command": command,
            "started": time.strftime("%Y-%m-%dT%H:%M:%S"),
        }
        os.ftruncate(fd, 0)
        os.pwrite(fd, (json.dumps(owner) + "\n").encode(), 0)
        workers = folder / WORKERS_LOCK_NAME
        _wait_for_workers(workers, wait_s)
        remove_temporaries(folder)
        try:
            yield workers
        finally:
            os.ftruncate(fd, 0)  # an empty file: two runs of the same config leave the same bytes
    finally:
        os.close(fd)  # releases the flock; the file stays (removing it would race a run that opened it)
