"""Local worker processes: they never outlive the main process."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

REPO = Path(__file__).parents[1]


def _running(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/status").read_text().split("State:")[1].split()[0]
    except (FileNotFoundError, IndexError):
        return False
    return state not in ("Z", "X")  # a zombie has exited (no init reaps it in some containers)


def test_workers_exit_when_the_main_process_is_killed(tmp_path):
    (tmp_path / "jobmod.py").write_text(
        textwrap.dedent(
            """
            import os, time
            def job(folder):
                open(os.path.join(folder, f"{os.getpid()}.pid"), "w").close()
                time.sleep(120)
                return os.getpid()
            """
        )
    )
    (tmp_path / "main.py").write_text(
        textwrap.dedent(
            f"""
            import sys
            sys.path[:0] = [{str(REPO)!r}, {str(tmp_path)!r}]
            from jobmod import job
            from toolkit.parallel import run_jobs
            if __name__ == "__main__":
                run_jobs(job, [({str(tmp_path)!r},)] * 2, print, workers=2)
            """
        )
    )
    main = subprocess.Popen([sys.executable, str(tmp_path / "main.py")])
    try:
        deadline = time.time() + 90
        while len(list(tmp_path.glob("*.pid"))) < 2 and time.time() < deadline:
            time.sleep(0.2)
        pids = [int(p.stem) for p in tmp_path.glob("*.pid")]
        assert len(pids) == 2 and all(_running(p) for p in pids)
    finally:
        main.send_signal(signal.SIGKILL)
        main.wait()
    deadline = time.time() + 5
    while any(_running(p) for p in pids) and time.time() < deadline:
        time.sleep(0.1)
    alive = [p for p in pids if _running(p)]
    for p in alive:
        os.kill(p, signal.SIGKILL)
    assert not alive, f"workers {alive} outlived the killed main process"
