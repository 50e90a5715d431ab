"""Ray nodes on the loopback address, as ``ray start`` makes them: what the executor benchmark and the
cluster test run on, and the commands docs/evaluation.md gives for a real cluster.

A Ray started inside the driver process (``ray.init()`` with no address) crashed here once in its
logging code before printing anything; a head started with ``ray start --head`` is the set-up users
have, and the driver then only connects to it (``ray_address``)."""

from __future__ import annotations

import socket
import subprocess
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path


def _ray_cli() -> str:
    return str(Path(sys.executable).parent / "ray")


def free_port() -> int:
    """A TCP port on 127.0.0.1 free at the time of the call."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def ray_node(*args: str, block: bool = False) -> subprocess.Popen | subprocess.CompletedProcess:
    """``ray start ARGS`` on 127.0.0.1; with ``block`` the node lives as long as the returned process's group
    (kill the group to lose the node), otherwise it runs detached until :func:`stop_nodes`."""
    cmd = [_ray_cli(), "start", *args, "--disable-usage-stats", "--node-ip-address=127.0.0.1"]
    if block:
        return subprocess.Popen(
            [*cmd, "--block"], start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
        )
    return subprocess.run(cmd, check=True, capture_output=True, timeout=120)


def stop_nodes() -> None:
    """``ray stop --force``: every Ray node of this machine."""
    subprocess.run([_ray_cli(), "stop", "--force"], capture_output=True, timeout=120)


@contextmanager
def loopback_head(cpus: int) -> Iterator[str]:
    """A Ray head on 127.0.0.1 offering ``cpus`` CPUs; yields its address, stops it on exit."""
    port = free_port()
    try:
        ray_node("--head", f"--port={port}", f"--num-cpus={cpus}", "--include-dashboard=false")
        yield f"127.0.0.1:{port}"
    finally:
        stop_nodes()
