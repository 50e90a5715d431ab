"""``safenav view PATH``: a recorded episode (or a saved .rrd) in the Rerun viewer."""

from __future__ import annotations

import subprocess
import sys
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


def view(path: Path, episode: str | None = None, save: Path | None = None) -> str:
    """Log the episode to ``save``, or open the viewer; without a display, save next to the episode."""
    if path.suffix == ".rrd":
        if not has_display():
            return f"no display here: copy {path} to a machine with one and run `rerun {path.name}`"
        subprocess.Popen([sys.executable, "-m", "rerun", str(path)])
        return f"opened {path} in the Rerun viewer"
    folder = _episode_folder(path, episode)
    if save is None and not has_display():
        save = folder / "episode.rrd"
        log_episode(folder, save=save)
        return f"no display here: wrote {save}; open it where there is one with `rerun {save.name}`"
    if save is not None:
        log_episode(folder, save=save)
        return f"wrote {save} (open it with `rerun {save}` or `safenav view {save}`)"
    log_episode(folder, spawn=True)
    return f"opened episode {folder.name} in the Rerun viewer"
