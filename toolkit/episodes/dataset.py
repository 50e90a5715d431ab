"""``safenav generate``: scenes + PointGoal episode splits from one YAML config.

Layout of a generated dataset (``output_dir``)::

    dataset.json                          config, toolkit version, per-split summary
    summary.md                            human-readable summary with the distance histogram
    scenes/<scene_id>/scene.json          SceneSpec
    scenes/<scene_id>/gt_map.{npy,yaml,png}  ground-truth clearance grid (ROS map_server style)
    scenes/<scene_id>/topdown.png         map with the first episode's start, goal and path
    scenes/<scene_id>/trackability.{npz,png}  ORB features seen per position x heading (rendered views)
    episodes/<split>/<split>.json.gz      PointNav-v1 episodes of the split
    episodes/<split>/content/<scene_id>.json.gz   per-scene episodes (habitat's content/ layout)

Generation (``toolkit.generate``) is resumable: a scene whose files exist and whose ``scene.json``
matches the config and seed is kept; every file is written atomically.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from pydantic import Field, model_validator

from toolkit.config import SafeName, StrictModel
from toolkit.episodes.episode import PointNavEpisode, read_episode_file, read_episodes
from toolkit.episodes.geodesic import GridGraph, shortest_path
from toolkit.episodes.sampler import EpisodeSamplerConfig
from toolkit.errors import ConfigError, DataError
from toolkit.io import confined
from toolkit.robot import RobotConfig
from toolkit.scenes.generator import FeaturelessLevels, SceneGenConfig
from toolkit.scenes.occupancy import OccupancyGrid
from toolkit.scenes.spec import SceneSpec
from toolkit.scenes.topdown import TopDown
from toolkit.scenes.trackability import TrackabilityConfig

SPLITS = ("train", "val", "test")


class Range(StrictModel):
    """A closed interval [lo, hi]."""

    lo: float = Field(ge=0, le=1)
    hi: float = Field(ge=0, le=1)

    @model_validator(mode="before")
    @classmethod
    def _from_pair(cls, v):
        if isinstance(v, int | float):
            return {"lo": v, "hi": v}
        if isinstance(v, list | tuple) and len(v) == 2:
            return {"lo": v[0], "hi": v[1]}
        return v


class FeaturelessRanges(StrictModel):
    """Share of plain (featureless) surface per kind, drawn per scene from these ranges."""

    walls: Range = Range(lo=0.0, hi=0.8)
    floor: Range = Range(lo=0.0, hi=0.5)
    furniture: Range = Range(lo=0.0, hi=0.5)


class SplitConfig(StrictModel):
    scenes: int = Field(0, ge=0, le=10000, description="number of scenes in the split")
    episodes_per_scene: int = Field(0, ge=0, le=5000)
    featureless_schedule: str = Field(
        "random",
        pattern="^(random|linspace)$",
        description="random: uniform in the ranges; linspace: scenes span lo..hi in order (feature-rich first)",
    )


class DatasetConfig(StrictModel):
    """A generated PointGoal dataset: scenes, featureless levels, episode rules, splits."""

    name: SafeName
    seed: int = 0
    output_dir: str = Field(description="where the dataset is written (relative to the working directory)")
    robot: RobotConfig = RobotConfig()
    scenes: SceneGenConfig = SceneGenConfig()
    featureless: FeaturelessRanges = FeaturelessRanges()
    episodes: EpisodeSamplerConfig = EpisodeSamplerConfig()
    splits: dict[str, SplitConfig] = Field(default_factory=dict)
    trackability: TrackabilityConfig = TrackabilityConfig()

    @model_validator(mode="after")
    def _check_splits(self) -> DatasetConfig:
        bad = set(self.splits) - set(SPLITS)
        if bad:
            raise ValueError(f"unknown split(s) {sorted(bad)}; use {SPLITS}")
        return self


def scene_seed(seed: int, split: str, index: int) -> int:
    """Independent, reproducible seed of scene ``index`` of ``split``."""
    return int(np.random.SeedSequence([seed, SPLITS.index(split), index]).generate_state(1)[0])


def featureless_levels(
    cfg: DatasetConfig, split: SplitConfig, index: int, rng: np.random.Generator
) -> FeaturelessLevels:
    ranges = cfg.featureless
    if split.featureless_schedule == "linspace":
        t = index / max(split.scenes - 1, 1)
        return FeaturelessLevels(*(r.lo + t * (r.hi - r.lo) for r in (ranges.walls, ranges.floor, ranges.furniture)))
    return FeaturelessLevels(*(float(rng.uniform(r.lo, r.hi)) for r in (ranges.walls, ranges.floor, ranges.furniture)))


def scene_dir(out: Path, scene_id: str) -> Path:
    return out / "scenes" / scene_id


def existing_scene(path: Path, seed: int, gen: dict) -> SceneSpec | None:
    try:
        spec = SceneSpec.load(path / "scene.json")
    except DataError:
        return None
    ok = spec.seed == seed and {k: v for k, v in spec.generator.items() if k != "featureless_target"} == gen
    maps_ok = all((path / f"gt_map.{ext}").is_file() for ext in ("npy", "yaml", "png"))
    return spec if ok and maps_ok else None


def topdown_image(
    spec: SceneSpec, grid: OccupancyGrid, robot: RobotConfig, episode: PointNavEpisode | None
) -> np.ndarray:
    view = TopDown(spec, grid, robot.height)
    if episode is not None:
        graph = GridGraph.from_mask(grid.navigable(robot.radius))
        start = grid.world_to_cell(*episode.start_position[:2])
        goal = grid.world_to_cell(*episode.goal.position[:2])
        cells = shortest_path(graph, start, goal)
        if cells:
            view.polyline(np.array([grid.cell_to_world(r, c) for r, c in cells]), (200, 80, 30))
        view.pose(episode.start_position[0], episode.start_position[1], episode.start_yaw, (40, 160, 40))
        view.marker(*episode.goal.position[:2], (40, 40, 220))
        view.label(f"{spec.scene_id}  ep {episode.episode_id}  geodesic {episode.info.geodesic_distance:.2f} m")
    return view.image


def geodesic_stats(values: list[float]) -> dict:
    if not values:
        return {}
    a = np.asarray(values)
    return {"min": round(float(a.min()), 3), "mean": round(float(a.mean()), 3), "max": round(float(a.max()), 3)}


def geodesic_histogram(values: list[float], width: float = 2.0) -> dict[str, int]:
    if not values:
        return {}
    top = int(math.ceil(max(values) / width))
    counts = np.histogram(values, bins=np.arange(0, (top + 1) * width, width))[0]
    return {f"{k * width:g}-{(k + 1) * width:g}": int(c) for k, c in enumerate(counts)}


def summary_markdown(name: str, summary: dict) -> str:
    lines = [
        f"# Dataset `{name}`",
        "",
        "| split | scenes | episodes | geodesic min / mean / max (m) | featureless walls / floor / furniture |",
        "|---|---|---|---|---|",
    ]
    for split, s in summary.items():
        g, f = s["geodesic_m"], s["featureless_mean"]
        geo = f"{g['min']} / {g['mean']} / {g['max']}" if g else "-"
        fl = f"{f['walls']} / {f['floor']} / {f['furniture']}" if f else "-"
        lines.append(f"| {split} | {s['scenes']} | {s['episodes']} | {geo} | {fl} |")
    for split, s in summary.items():
        if not s["geodesic_histogram"]:
            continue
        lines += ["", f"Geodesic distance histogram, {split}:", "", "```"]
        peak = max(s["geodesic_histogram"].values()) or 1
        for b, c in s["geodesic_histogram"].items():
            lines.append(f"{b:>8} m | {'#' * int(round(30 * c / peak)):<30} {c}")
        lines.append("```")
    return "\n".join(lines) + "\n"


def check_scenes(wanted: list[str], available, split: str, dataset) -> None:
    """A config's ``scenes`` must name scenes of the split: the first unknown ones and the fix, if not."""
    unknown = sorted(set(wanted) - set(available))
    if unknown:
        raise ConfigError(
            f"scenes {unknown[:5]} are not in split '{split}' of {dataset} (it has {sorted(available)[:3]}...); "
            "generate them first (safenav generate) or fix 'scenes'"
        )


def read_split_episodes(dataset_dir: str | Path, split: str) -> list[PointNavEpisode]:
    """A split's episodes in habitat-lab's layout: where the top-level ``<split>.json.gz`` lists
    ``content_scenes`` (and holds no episodes itself), those scenes' ``content/<scene>.json.gz`` in that order;
    else the top-level file's own episodes (datasets written before 2026-12-17 hold them there)."""
    folder = Path(dataset_dir) / "episodes" / split
    episodes, meta = read_episode_file(folder / f"{split}.json.gz")
    listed = meta.get("content_scenes")
    if listed is None:
        return episodes
    if episodes or not isinstance(listed, list) or not all(isinstance(s, str) for s in listed):
        raise DataError(f"{folder / f'{split}.json.gz'}: content_scenes must be a list of scene ids beside no episodes")
    out: list[PointNavEpisode] = []
    for scene in listed:
        out += read_episodes(confined(folder / "content", f"{scene}.json.gz"))
    seen: set[str] = set()
    dup = next((e.episode_id for e in out if e.episode_id in seen or seen.add(e.episode_id)), None)
    if dup is not None:
        raise DataError(f"{folder}: episode_id {dup!r} appears in more than one content file")
    return out


def load_split(dataset_dir: str | Path, split: str) -> tuple[list[PointNavEpisode], dict[str, Path]]:
    """Episodes of a split and the scene file of each scene they use."""
    dataset_dir = Path(dataset_dir)
    episodes = read_split_episodes(dataset_dir, split)
    scenes = {e.scene_id: scene_dir(dataset_dir, e.scene_id) / "scene.json" for e in episodes}
    return episodes, scenes
