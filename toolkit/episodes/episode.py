"""The PointGoal episode record and its habitat-lab ``PointNav-v1`` json.gz file format.

Field names follow habitat-lab (``episode_id``, ``scene_id``, ``start_position``, ``start_rotation``,
``goals[{position, radius}]``, ``info.geodesic_distance``, ``info.euclidean_distance``). Unlike habitat
(y up), positions here are **z up** in metres and rotations are quaternions ``[x, y, z, w]`` about z;
every file says so in its top-level ``coordinate_frame`` block, and the loader refuses any other frame.
"""

from __future__ import annotations

import gzip
import json
import math
from pathlib import Path

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from toolkit.config import check_safe_name
from toolkit.errors import DataError
from toolkit.geometry import quat_xyzw_to_yaw
from toolkit.io import atomic_write_bytes, gzip_bytes

FORMAT = "PointNav-v1"
COORDINATE_FRAME = {"up": "z", "units": "m", "rotation": "quaternion xyzw about +z", "handedness": "right"}


class Goal(BaseModel):
    model_config = ConfigDict(extra="allow")
    position: tuple[float, float, float]
    radius: float = Field(0.2, gt=0)


class EpisodeInfo(BaseModel):
    model_config = ConfigDict(extra="allow")
    geodesic_distance: float = Field(gt=0)
    euclidean_distance: float = Field(gt=0)


class PointNavEpisode(BaseModel):
    """One PointGoal task: start pose, goal, and the ground-truth distances between them."""

    model_config = ConfigDict(extra="allow")
    episode_id: str
    scene_id: str
    start_position: tuple[float, float, float]
    start_rotation: tuple[float, float, float, float]
    goals: list[Goal] = Field(min_length=1)
    info: EpisodeInfo

    @field_validator("episode_id", "scene_id")
    @classmethod
    def _safe_ids(cls, v: str, info) -> str:
        return check_safe_name(v, info.field_name)

    @model_validator(mode="after")
    def _check(self) -> PointNavEpisode:
        if self.info.geodesic_distance + 1e-6 < self.info.euclidean_distance:
            raise ValueError("geodesic_distance is smaller than euclidean_distance")
        n = math.sqrt(sum(q * q for q in self.start_rotation))
        if abs(n - 1) > 1e-3:
            raise ValueError(f"start_rotation is not a unit quaternion (norm {n:.4f})")
        return self

    @property
    def start_yaw(self) -> float:
        return quat_xyzw_to_yaw(self.start_rotation)

    @property
    def goal(self) -> Goal:
        return self.goals[0]


def write_episodes(path: str | Path, episodes: list[PointNavEpisode], **extra) -> Path:
    """Write a deterministic ``*.json.gz`` (sorted keys, gzip mtime 0)."""
    doc = {
        "format": FORMAT,
        "coordinate_frame": COORDINATE_FRAME,
        "episodes": [e.model_dump(mode="json") for e in episodes],
        **extra,
    }
    return atomic_write_bytes(path, gzip_bytes(json.dumps(doc, sort_keys=True).encode()))


def read_episodes(path: str | Path) -> list[PointNavEpisode]:
    """Load and validate a PointNav-v1 file written by :func:`write_episodes`."""
    return read_episode_file(path)[0]


def read_episode_file(path: str | Path) -> tuple[list[PointNavEpisode], dict]:
    """The episodes of a PointNav-v1 file and its other top-level keys (e.g. ``content_scenes``)."""
    path = Path(path)
    if not path.is_file():
        raise DataError(f"episode file not found: {path} (generate it with `safenav generate CONFIG`)")
    try:
        with gzip.open(path, "rt") as f:
            doc = json.load(f)
    except (OSError, EOFError, json.JSONDecodeError) as exc:
        raise DataError(f"{path}: corrupt episode file ({exc}); regenerate it with `safenav generate`") from exc
    frame = doc.get("coordinate_frame")
    if frame != COORDINATE_FRAME:
        raise DataError(
            f"{path}: coordinate_frame {frame!r} is not this toolkit's {COORDINATE_FRAME}; "
            "habitat (y-up) files must be converted first"
        )
    try:
        episodes = [PointNavEpisode.model_validate(e) for e in doc["episodes"]]
    except (KeyError, TypeError, ValidationError) as exc:
        raise DataError(f"{path}: invalid episode record: {exc}") from exc
    seen: set[str] = set()
    dup = next((e.episode_id for e in episodes if e.episode_id in seen or seen.add(e.episode_id)), None)
    if dup is not None:
        raise DataError(f"{path}: episode_id {dup!r} appears more than once; ids must be unique in a split")
    return episodes, {k: v for k, v in doc.items() if k != "episodes"}


def group_by_scene(episodes: list[PointNavEpisode]) -> dict[str, list[PointNavEpisode]]:
    """The episodes of each scene, in their order (scenes in order of first appearance)."""
    by_scene: dict[str, list[PointNavEpisode]] = {}
    for e in episodes:
        by_scene.setdefault(e.scene_id, []).append(e)
    return by_scene
