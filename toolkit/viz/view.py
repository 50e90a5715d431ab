"""``safenav view PATH``: a recorded episode (or a saved .rrd) in the Rerun viewer."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import tempfile
from pathlib import Path

from toolkit.errors import DataError
from toolkit.record.rerun_log import has_display, log_episode


def _episode_folder(path: Path, episode: str | None) -> Path:
    if (path / "frames.parquet").is_file():
        return path
    eps = path / "episodes"
    if not eps.is_dir():
        raise DataError(f"{path} is neither a recorded dataset nor an episode folder (it has no frames.parquet)")
    if episode is not None:
        folder = eps / episode
        if not folder.is_dir():
            names = sorted(p.name for p in eps.iterdir() if not p.name.startswith("."))
            raise DataError(f"episode '{episode}' is not in {path}; it has {', '.join(names[:10])}")
        return folder
    first = sorted(p for p in eps.iterdir() if p.is_dir() and not p.name.startswith("."))
    if not first:
        raise DataError(f"{path} has no recorded episodes yet")
    return first[0]


def web_command(rrd: Path, port: int) -> list[str]:
    """The Rerun command that serves ``rrd`` in its web viewer on 127.0.0.1:``port``, the recording itself
    from Rerun's gRPC server on the next port (two served recordings do not share a data port)."""
    return [
        sys.executable,
        "-m",
        "rerun",
        "--serve-web",
        "--bind",
        "127.0.0.1",
        "--web-viewer-port",
        str(port),
        "--port",
        str(port + 1),
        str(rrd),
    ]


def web_url(port: int) -> str:
    """The page that opens the recording served by :func:`web_command` (the bare page shows Rerun's
    welcome screen: the viewer connects to the data server named in ``url``)."""
    return f"http://127.0.0.1:{port}/?url=rerun%2Bhttp%3A%2F%2F127.0.0.1%3A{port + 1}%2Fproxy"


def serve_web(rrd: Path, port: int = 9090) -> str:
    """Serve a recording in Rerun's web viewer until interrupted (Ctrl-C)."""
    url = web_url(port)
    tunnel = f"ssh -L {port}:127.0.0.1:{port} -L {port + 1}:127.0.0.1:{port + 1}"
    print(f"serving {rrd} in Rerun's web viewer at {url} (Ctrl-C stops; from another machine: {tunnel})")
    proc = subprocess.Popen(web_command(rrd, port))  # in our process group: Ctrl-C reaches it too
    try:
        proc.wait()
    except KeyboardInterrupt:
        try:
            proc.wait(timeout=5)
        except subprocess.TimeoutExpired:
            proc.kill()
    return f"stopped serving {url}"


def stop_group(proc: subprocess.Popen) -> None:
    """Stop a process started in a session of its own, with its children (Rerun's wrapper starts the
    viewer binary, which outlives a plain terminate of the wrapper)."""
    for sig in (signal.SIGTERM, signal.SIGKILL):
        try:
            os.killpg(proc.pid, sig)
        except ProcessLookupError:
            return
        try:
            proc.wait(timeout=5)
            return
        except subprocess.TimeoutExpired:
            continue


def view(path: Path, episode: str | None = None, save: Path | None = None, web: int | None = None) -> str:
    """Open the episode (or a saved .rrd) in the viewer, ``save`` it to an .rrd, or serve it in the browser on
    port ``web``. Nothing is ever written into a dataset: without a display it needs ``save`` or ``web``."""
    if web is not None and not 1 <= web <= 65534:
        raise DataError(f"--port {web}: the page needs a port in 1-65534 (the recording is served on the next one)")
    if path.suffix == ".rrd":
        if not path.is_file():
            raise DataError(f"{path} does not exist")
        if web is not None:
            return serve_web(path, web)
        if not has_display():
            raise DataError(f"no display here: serve {path} in a browser with `safenav view {path} --web`")
        subprocess.Popen([sys.executable, "-m", "rerun", str(path)])
        return f"opened {path} in the Rerun viewer"
    folder = _episode_folder(path, episode)
    if web is not None:
        with tempfile.TemporaryDirectory() as tmp:
            rrd = Path(tmp) / f"{folder.name}.rrd"
            log_episode(folder, save=rrd)
            return serve_web(rrd, web)
    if save is not None:
        log_episode(folder, save=save)
        return f"wrote {save} (open it with `rerun {save}` or `safenav view {save}`)"
    if not has_display():
        raise DataError(
            f"no display here: write the recording with `safenav view {path} --save FILE.rrd`, or serve it in a "
            f"browser with `safenav view {path} --web`"
        )
    log_episode(folder, spawn=True)
    return f"opened episode {folder.name} in the Rerun viewer"
