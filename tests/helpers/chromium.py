"""Headless Chromium driven over the DevTools protocol: open a page, wait until its screenshot shows what
the caller looks for, return that screenshot. Used by the web-viewer test: Rerun's viewer paints into one
WebGL canvas (software-rasterised here through SwiftShader), so what it shows is judged by pixels."""

from __future__ import annotations

import base64
import json
import os
import re
import shutil
import signal
import subprocess
import tempfile
import time
import urllib.request
from collections.abc import Callable

import cv2
import numpy as np


def _devtools_url(proc: subprocess.Popen, seconds: float) -> str:
    """The DevTools HTTP address chromium prints on stderr (waits at most ``seconds``, silent or not: a
    thread reads the lines, so a buffered line is never missed and a silent chromium never blocks us)."""
    import queue
    import threading

    lines: queue.Queue = queue.Queue()

    def pump() -> None:  # keeps draining stderr afterwards too: a full pipe would stall chromium
        for ln in proc.stderr:
            lines.put(ln)

    threading.Thread(target=pump, daemon=True).start()
    deadline = time.time() + seconds
    while time.time() < deadline:
        try:
            line = lines.get(timeout=max(deadline - time.time(), 0.01))
        except queue.Empty:
            break
        found = re.search(r"DevTools listening on ws://127\.0\.0\.1:(\d+)/", line)
        if found:
            return f"http://127.0.0.1:{found.group(1)}"
    raise RuntimeError(f"chromium did not open its DevTools port within {seconds:.0f} s")


def screenshot_when(url: str, ready: Callable[[np.ndarray], bool], seconds: float = 180.0) -> np.ndarray:
    """Load ``url`` in headless Chromium (1280 x 800) and return the first RGB screenshot for which
    ``ready`` is true, polling every 2 s; raises TimeoutError with the last screenshot's shape otherwise."""
    import websocket

    profile = tempfile.mkdtemp(prefix="chromium-")
    cmd = [
        "chromium",
        "--headless=new",
        "--no-sandbox",  # tests run as root in containers
        "--disable-dev-shm-usage",  # containers give /dev/shm 64 MB
        "--use-angle=swiftshader",
        "--enable-unsafe-swiftshader",
        "--window-size=1280,800",
        "--remote-debugging-port=0",
        f"--user-data-dir={profile}",
        "about:blank",
    ]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, start_new_session=True)
    ws = None
    try:
        base = _devtools_url(proc, 60)
        page = next(t for t in json.loads(urllib.request.urlopen(f"{base}/json").read()) if t["type"] == "page")
        ws = websocket.create_connection(page["webSocketDebuggerUrl"], timeout=60)
        calls = iter(range(1, 1_000_000))

        def call(method: str, **params) -> dict:
            n = next(calls)
            ws.send(json.dumps({"id": n, "method": method, "params": params}))
            while True:  # events are not enabled, so only replies arrive
                reply = json.loads(ws.recv())
                if reply.get("id") == n:
                    return reply.get("result", {})

        call("Page.navigate", url=url)
        deadline, image = time.time() + seconds, None
        while time.time() < deadline:
            time.sleep(2.0)
            png = base64.b64decode(call("Page.captureScreenshot", format="png")["data"])
            image = cv2.cvtColor(cv2.imdecode(np.frombuffer(png, np.uint8), cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB)
            if ready(image):
                return image
        raise TimeoutError(f"the page never showed what was expected in {seconds:.0f} s (last shot {image.shape})")
    finally:
        if ws is not None:
            ws.close()
        os.killpg(proc.pid, signal.SIGKILL)  # its renderer and GPU processes too
        proc.wait()
        shutil.rmtree(profile, ignore_errors=True)
