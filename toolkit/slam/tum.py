"""TUM RGB-D layout: ``rgb/``, ``depth/`` (16-bit PNG, metres x 5000), ``rgb.txt``, ``depth.txt``,
``associations.txt``, ``groundtruth.txt`` (``timestamp tx ty tz qx qy qz qw``, camera-to-world,
optical frame). The toolkit adds ``camera.yaml`` (intrinsics); real TUM sequences lack it and take a
camera preset instead. ORB-SLAM2/3, evo and the TUM tools read these folders as they are.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from toolkit.errors import DataError
from toolkit.images import write_png
from toolkit.io import atomic_write_text
from toolkit.se3 import from_tum, to_tum
from toolkit.slam.camera import PinholeCamera

DEPTH_SCALE = 5000.0


def write_trajectory(path: str | Path, timestamps, poses, comment: str | None = None) -> Path:
    """A TUM trajectory file; ``comment`` becomes a header line (``#``) above the column names."""
    lines = ([f"# {comment}"] if comment else []) + ["# timestamp tx ty tz qx qy qz qw"]
    lines += [f"{t:.6f} " + " ".join(f"{v:.9f}" for v in to_tum(T)) for t, T in zip(timestamps, poses, strict=True)]
    return atomic_write_text(path, "\n".join(lines) + "\n")


def read_trajectory(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    path = Path(path)
    if not path.is_file():
        raise DataError(f"trajectory file {path} not found")
    rows = [ln.split() for ln in path.read_text().splitlines() if ln.strip() and not ln.startswith("#")]
    try:
        data = np.array(rows, float)
    except ValueError as exc:
        raise DataError(f"{path}: not a TUM trajectory (timestamp tx ty tz qx qy qz qw): {exc}") from exc
    if data.ndim != 2 or data.shape[1] != 8:
        raise DataError(f"{path}: expected 8 columns per line, got {data.shape}")
    return data[:, 0], np.array([from_tum(r[1:]) for r in data])


def _rows(path: Path, fields: int) -> list[tuple[float, list[str]]]:
    """The data lines of a TUM list file as (timestamp, fields), with a clear error for a malformed one."""
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError as e:
        raise DataError(f"{path} is not a text file ({e.reason} at byte {e.start}): is it a TUM list?") from e
    rows = []
    for n, ln in enumerate(text.splitlines(), 1):
        if not ln.strip() or ln.lstrip().startswith("#"):
            continue
        parts = ln.split()
        try:
            if len(parts) < fields:
                raise ValueError(f"{len(parts)} fields, {fields} needed")
            t = float(parts[0])
            if not math.isfinite(t):
                raise ValueError(f"timestamp {parts[0]} is not a finite number")
            if rows and t <= rows[-1][0]:
                raise ValueError(f"timestamp {parts[0]} is not after the previous line's {rows[-1][0]}")
            rows.append((t, parts[1:fields]))
        except ValueError as e:
            raise DataError(f"{path}:{n}: malformed line {ln[:60]!r} ({e}); TUM lists read 'timestamp file ...'") from e
    return rows


def _read_list(path: Path) -> list[tuple[float, str]]:
    return [(t, f[0]) for t, f in _rows(path, 2)]


@dataclass
class TumFrame:
    timestamp: float
    rgb_path: Path
    depth_path: Path

    def load(self, depth_scale: float = DEPTH_SCALE) -> tuple[np.ndarray, np.ndarray]:
        bgr = cv2.imread(str(self.rgb_path), cv2.IMREAD_COLOR)
        raw = cv2.imread(str(self.depth_path), cv2.IMREAD_UNCHANGED)
        if bgr is None or raw is None:
            raise DataError(f"cannot read frame {self.rgb_path} / {self.depth_path} (missing or corrupt PNG)")
        return cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB), raw.astype(np.float32) / depth_scale


def read_sequence(folder: str | Path, max_dt: float = 0.02) -> list[TumFrame]:
    """Frames of a TUM folder, from associations.txt or by associating rgb.txt and depth.txt in time."""
    folder = Path(folder)
    assoc = folder / "associations.txt"
    if assoc.is_file():
        frames = [TumFrame(t, folder / rgb, folder / dep) for t, (rgb, _t_d, dep) in _rows(assoc, 4)]
        if not frames:
            raise DataError(f"{assoc} lists no frames: an empty or comment-only associations file")
        return frames
    if not (folder / "rgb.txt").is_file() or not (folder / "depth.txt").is_file():
        raise DataError(f"{folder} is not a TUM RGB-D folder (no associations.txt, rgb.txt or depth.txt)")
    depth = _read_list(folder / "depth.txt")
    td = np.array([t for t, _ in depth])
    frames = []
    for t, rgb in _read_list(folder / "rgb.txt") if depth else []:
        j = int(np.argmin(np.abs(td - t)))
        if abs(td[j] - t) <= max_dt:
            frames.append(TumFrame(t, folder / rgb, folder / depth[j][1]))
    if not frames:
        raise DataError(f"{folder}: no rgb.txt frame has a depth.txt frame within {max_dt} s (empty lists?)")
    return frames


class SequenceWriter:
    """Writes frames into a TUM folder; the text files are written (atomically) by :meth:`close`."""

    def __init__(self, folder: str | Path, camera: PinholeCamera):
        self.folder = Path(folder)
        (self.folder / "rgb").mkdir(parents=True, exist_ok=True)
        (self.folder / "depth").mkdir(parents=True, exist_ok=True)
        self.camera = camera
        self.rows: list[tuple[float, np.ndarray | None]] = []

    def add(self, t: float, rgb: np.ndarray, depth: np.ndarray, T_world_camera: np.ndarray | None = None) -> None:
        name = f"{t:.6f}.png"
        write_png(self.folder / "rgb" / name, rgb)
        write_png(self.folder / "depth" / name, np.clip(np.rint(depth * DEPTH_SCALE), 0, 65535).astype(np.uint16))
        self.rows.append((t, T_world_camera))

    def close(self) -> Path:
        f = self.folder
        head = "# written by the Safe-Nav toolkit\n# timestamp filename\n"
        atomic_write_text(f / "rgb.txt", head + "".join(f"{t:.6f} rgb/{t:.6f}.png\n" for t, _ in self.rows))
        atomic_write_text(f / "depth.txt", head + "".join(f"{t:.6f} depth/{t:.6f}.png\n" for t, _ in self.rows))
        atomic_write_text(
            f / "associations.txt",
            "".join(f"{t:.6f} rgb/{t:.6f}.png {t:.6f} depth/{t:.6f}.png\n" for t, _ in self.rows),
        )
        gt = [(t, T) for t, T in self.rows if T is not None]
        if gt:
            write_trajectory(f / "groundtruth.txt", [t for t, _ in gt], [T for _, T in gt])
        atomic_write_text(f / "camera.yaml", self.camera.to_yaml())
        return f
