"""Local worker processes: they never outlive the main process, even inside a native call that holds the GIL."""

from __future__ import annotations

import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest
from conftest import child_pids, kill_and_check_workers, process_running

REPO = Path(__file__).parents[1]


# time.sleep releases the GIL; a catastrophically backtracking regex runs for minutes in C without releasing
# it (as a renderer compiling shaders or a scene loading does): the worker's watching thread cannot run
WAITS = {"sleeping": "time.sleep(120)", "holding the GIL": 're.match(r"(a+)+$", "a" * 40 + "b")'}


@pytest.mark.parametrize("wait", WAITS)
def test_workers_exit_when_the_main_process_is_killed(tmp_path, wait):
    (tmp_path / "jobmod.py").write_text(
        textwrap.dedent(
            f"""
            import os, re, time
            def job(folder):
                open(os.path.join(folder, f"{{os.getpid()}}.pid"), "w").close()
                {WAITS[wait]}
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
        pids = {int(p.stem) for p in tmp_path.glob("*.pid")}
        assert len(pids) == 2 and all(process_running(p) for p in pids)
        assert pids <= child_pids(main.pid)
    finally:
        kill_and_check_workers(main, seconds=5)
