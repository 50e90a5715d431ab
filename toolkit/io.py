"""Atomic file writes: write to a temporary name in the same folder, fsync, then rename.

A reader never sees a half-written file, and a killed process leaves at most a ``*.tmp-*`` file
that the next run ignores and overwrites.
"""

from __future__ import annotations

import gzip
import hashlib
import io
import json
import math
import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import IO

from toolkit.errors import DataError

_UMASK = os.umask(0)
os.umask(_UMASK)


def atomic_write(path: str | Path, write: Callable[[IO[bytes]], None]) -> Path:
    """Call ``write(fileobj)`` on a temporary file and rename it to ``path`` when it succeeds."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.tmp-", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp, 0o666 & ~_UMASK)  # mkstemp creates 0600; give the file the usual permissions
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def atomic_write_bytes(path: str | Path, data: bytes) -> Path:
    return atomic_write(path, lambda f: f.write(data))


def atomic_write_text(path: str | Path, text: str) -> Path:
    return atomic_write_bytes(path, text.encode())


def confined(root: str | Path, *names: str) -> Path:
    """``root / names...``, refused (DataError) unless each name is one path component and the joined path,
    normalised, lies under ``root``: ids and names from data or configs never write elsewhere. Normalised
    lexically, not through symlinks, so a user's own symlinked output folder keeps working."""
    base = os.path.normpath(os.path.abspath(root))
    path = os.path.normpath(os.path.join(base, *names))
    for name in names:
        if not name or name in (".", "..") or os.sep in name or (os.altsep and os.altsep in name):
            raise DataError(f"{name!r} is not a single file or folder name (it would leave {root}): rename it")
    if os.path.commonpath([base, path]) != base or path == base:
        raise DataError(f"{os.path.join(*names)!r} resolves outside {root}: rename it")
    return Path(path)


def gzip_bytes(data: bytes) -> bytes:
    """Deterministic gzip (no file name, mtime 0), so equal inputs give equal files."""
    buf = io.BytesIO()
    with gzip.GzipFile(filename="", mode="wb", fileobj=buf, mtime=0) as gz:
        gz.write(data)
    return buf.getvalue()


def sha256_file(path: str | Path, chunk: int = 1 << 20) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        while block := f.read(chunk):
            h.update(block)
    return h.hexdigest()


def _why_null(x: float) -> str:
    return "not a number (NaN)" if math.isnan(x) else ("+" if x > 0 else "-") + "infinity"


def _finite(obj):
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        out = {k: _finite(v) for k, v in obj.items()}
        for k, v in obj.items():  # a reader of the file sees why a number is missing
            if isinstance(v, float) and not math.isfinite(v):
                out.setdefault(f"{k}_null_reason", f"the value was {_why_null(v)}")
        return out
    if isinstance(obj, (list, tuple)):
        return [_finite(v) for v in obj]
    return obj


def json_text(obj, **kwargs) -> str:
    """``json.dumps`` that always writes valid JSON: NaN and infinities become ``null`` (a bare ``NaN`` is
    not JSON and breaks other readers); in a mapping, ``<key>_null_reason`` says what the value was."""
    return json.dumps(_finite(obj), allow_nan=False, **kwargs)
