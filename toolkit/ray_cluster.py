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
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    if done.returncode != 0:  # Ray's own message, not a bare CalledProcessError
        tail = (done.stderr or done.stdout).strip().splitlines()[-3:]
        raise RuntimeError(f"`ray start {' '.join(args)}` failed (exit {done.returncode}): {' '.join(tail)}")
    return done


@contextmanager
def loopback_token() -> Iterator[None]:
    """A fresh Ray authentication token shared by this process and the nodes it starts (Ray >= 2.5x turns
    token authentication on by default: a head without a token refuses to start). The token lives in a
    temporary file named by ``RAY_AUTH_TOKEN_PATH`` for as long as the context, never in ~/.ray; with a Ray
    that has no token authentication this changes nothing."""
    import os
    import secrets
    import tempfile

    saved = os.environ.get("RAY_AUTH_TOKEN_PATH")
    with tempfile.TemporaryDirectory(prefix="safenav-ray-") as tmp:
        path = Path(tmp) / "auth_token"
        path.write_text(secrets.token_hex(32))  # what `ray get-auth-token --generate` makes: 256 random bits
        path.chmod(0o600)
        os.environ["RAY_AUTH_TOKEN_PATH"] = str(path)
        try:
            yield
        finally:
            if saved is None:
                os.environ.pop("RAY_AUTH_TOKEN_PATH", None)
            else:
                os.environ["RAY_AUTH_TOKEN_PATH"] = saved


def stop_nodes() -> None:
    """``ray stop --force``: every Ray node of this machine."""
    subprocess.run([_ray_cli(), "stop", "--force"], capture_output=True, timeout=120)


@contextmanager
def loopback_head(cpus: int) -> Iterator[str]:
    """A Ray head on 127.0.0.1 offering ``cpus`` CPUs; yields its address, stops it on exit."""
    port = free_port()
    with loopback_token():
        try:
            ray_node("--head", f"--port={port}", f"--num-cpus={cpus}", "--include-dashboard=false")
            yield f"127.0.0.1:{port}"
        finally:
            stop_nodes()
