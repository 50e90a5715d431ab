"""Local worker processes: they never outlive the main process."""

from __future__ import annotations

import subprocess
import sys
import textwrap
import time
from pathlib import Path

from conftest import child_pids, kill_and_check_workers, process_running

REPO = Path(__file__).parents[1]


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
        pids = {int(p.stem) for p in tmp_path.glob("*.pid")}
        assert len(pids) == 2 and all(process_running(p) for p in pids)
        assert pids <= child_pids(main.pid)
    finally:
        kill_and_check_workers(main, seconds=5)
