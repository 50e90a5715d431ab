"""Reading recorded datasets: episodes, frames (lazy images) and a ``torch`` dataset over frames.

ds = RecordedDataset("data/record-demo")
ep = ds.episodes[0]
ep.frames                 # pandas DataFrame of frames.parquet
ep.rgb(0), ep.depth(0)    # HxWx3 uint8, HxW float32 metres, read on demand
FrameDataset(ds, fields=("rgb", "depth", "n_features", "tracking_state"))
"""

from __future__ import annotations

import json
from functools import cached_property
from pathlib import Path

import cv2
import numpy as np
import pandas as pd
import torch

from toolkit.errors import DataError
from toolkit.record.frames import read_episode_info, read_frames_table
from toolkit.record.manifest import episode_folders
from toolkit.slam.tum import DEPTH_SCALE

IMAGE_FIELDS = ("rgb", "depth")


class RecordedEpisode:
    def __init__(self, folder: Path):
        self.folder = folder
        self.id = folder.name

    @cached_property
    def info(self) -> dict:
        """episode.json: the episode spec, its outcome and frame count."""
        return read_episode_info(self.folder)

    @cached_property
    def frames(self) -> pd.DataFrame:
        return read_frames_table(self.folder).to_pandas()

    def __len__(self) -> int:
        return len(self.frames)

    def _image(self, kind: str, i: int, flags: int) -> np.ndarray:
        path = self.folder / kind / f"{self.frames['timestamp'].iat[i]:.6f}.png"
        img = cv2.imread(str(path), flags)
        if img is None:
            raise DataError(
                f"{path} is missing or unreadable; run `safenav dataset verify {self.folder.parent.parent}`"
            )
        return img

    def rgb(self, i: int) -> np.ndarray:
        return cv2.cvtColor(self._image("rgb", i, cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB)

    def depth(self, i: int) -> np.ndarray:
        return self._image("depth", i, cv2.IMREAD_UNCHANGED).astype(np.float32) / DEPTH_SCALE


class RecordedDataset:
    """A folder written by ``safenav record``."""

    def __init__(self, root: str | Path):
        self.root = Path(root)
        if not (self.root / "manifest.json").is_file():
            raise DataError(f"{self.root} has no manifest.json: not a recorded dataset (make one with safenav record)")
        self.manifest = json.loads((self.root / "manifest.json").read_text())
        self.episodes = [RecordedEpisode(f) for f in episode_folders(self.root)]

    def __iter__(self):
        return iter(self.episodes)

    def frames(self) -> pd.DataFrame:
        """All frames with an ``episode_id`` column."""
        return pd.concat([ep.frames.assign(episode_id=ep.id) for ep in self.episodes], ignore_index=True)


class FrameDataset(torch.utils.data.Dataset):
    """Frames of a recorded dataset as dicts of tensors; images load lazily per item."""

    def __init__(self, dataset: RecordedDataset, fields: tuple[str, ...] = ("rgb", "depth", "n_features")):
        self.dataset, self.fields = dataset, fields
        self.index = [(e, i) for e, ep in enumerate(dataset.episodes) for i in range(len(ep))]
        unknown = [
            f for f in fields if f not in IMAGE_FIELDS and dataset.episodes and f not in dataset.episodes[0].frames
        ]
        if unknown:
            raise DataError(f"unknown frame fields {unknown}; choose from rgb, depth and the frames.parquet columns")

    def __len__(self) -> int:
        return len(self.index)

    def __getitem__(self, k: int) -> dict:
        e, i = self.index[k]
        ep = self.dataset.episodes[e]
        out = {}
        for f in self.fields:
            if f == "rgb":
                out[f] = torch.from_numpy(ep.rgb(i)).permute(2, 0, 1)
            elif f == "depth":
                out[f] = torch.from_numpy(ep.depth(i))[None]
            else:
                v = ep.frames[f].iat[i]
                out[f] = torch.tensor(v) if isinstance(v, (int, float, np.number, bool, np.bool_)) else v
        return out
