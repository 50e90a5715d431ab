"""``safenav generate``: scenes + PointGoal episode splits from one YAML config.

Layout of a generated dataset (``output_dir``)::

    dataset.json                          config, toolkit version, per-split summary
    summary.md                            human-readable summary with the distance histogram
    scenes/<scene_id>/scene.json          SceneSpec
    scenes/<scene_id>/gt_map.{npy,yaml,png}  ground-truth clearance grid (ROS map_server style)
    scenes/<scene_id>/topdown.png         map with the first episode's start, goal and path
    episodes/<split>/<split>.json.gz      PointNav-v1 episodes of the split
    episodes/<split>/content/<scene_id>.json.gz   per-scene episodes (habitat's content/ layout)

Generation is resumable: a scene whose files exist and whose ``scene.json`` matches the config and
seed is kept; every file is written atomically.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
from pydantic import Field, model_validator

from toolkit import __version__
from toolkit.config import StrictModel
from toolkit.episodes.episode import PointNavEpisode, read_episodes, write_episodes
from toolkit.episodes.geodesic import GridGraph, shortest_path
from toolkit.episodes.sampler import EpisodeSamplerConfig, sample_episodes
from toolkit.errors import DataError
from toolkit.io import atomic_write_bytes, atomic_write_text
from toolkit.progress import progress
from toolkit.scenes.generator import FeaturelessLevels, SceneGenConfig, generate_scene
from toolkit.scenes.occupancy import OccupancyGrid, compute_occupancy
from toolkit.scenes.spec import SceneSpec
from toolkit.scenes.topdown import TopDown
from toolkit.sim.robot import RobotConfig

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
    scenes: int = Field(0, ge=0, description="number of scenes in the split")
    episodes_per_scene: int = Field(0, ge=0)
    featureless_schedule: str = Field(
        "random",
        pattern="^(random|linspace)$",
        description="random: uniform in the ranges; linspace: scenes span lo..hi in order (feature-rich first)",
    )


class DatasetConfig(StrictModel):
    """A generated PointGoal dataset: scenes, featureless levels, episode rules, splits."""

    name: str
    seed: int = 0
    output_dir: str = Field(description="where the dataset is written (relative to the working directory)")
    robot: RobotConfig = RobotConfig()
    scenes: SceneGenConfig = SceneGenConfig()
    featureless: FeaturelessRanges = FeaturelessRanges()
    episodes: EpisodeSamplerConfig = EpisodeSamplerConfig()
    splits: dict[str, SplitConfig] = Field(default_factory=dict)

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


def _scene_dir(out: Path, scene_id: str) -> Path:
    return out / "scenes" / scene_id


def _existing_scene(path: Path, seed: int, gen: dict) -> SceneSpec | None:
    try:
        spec = SceneSpec.load(path / "scene.json")
    except DataError:
        return None
    ok = spec.seed == seed and {k: v for k, v in spec.generator.items() if k != "featureless_target"} == gen
    maps_ok = all((path / f"gt_map.{ext}").is_file() for ext in ("npy", "yaml", "png"))
    return spec if ok and maps_ok else None


def _topdown(spec: SceneSpec, grid: OccupancyGrid, robot: RobotConfig, episode: PointNavEpisode | None) -> np.ndarray:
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


def generate_dataset(cfg: DatasetConfig, out: Path | None = None) -> Path:
    """Generate (or complete) the dataset of ``cfg`` under ``out`` (default ``cfg.output_dir``)."""
    import cv2

    out = Path(out or cfg.output_dir)
    out.mkdir(parents=True, exist_ok=True)
    gen = cfg.scenes.model_dump(mode="json")
    summary: dict[str, dict] = {}
    jobs = [(s, i) for s in SPLITS if s in cfg.splits for i in range(cfg.splits[s].scenes)]
    per_split: dict[str, list[PointNavEpisode]] = {s: [] for s in cfg.splits}
    levels_seen: dict[str, list[dict]] = {s: [] for s in cfg.splits}
    with progress() as bar:
        task = bar.add_task(f"generating {cfg.name}", total=len(jobs))
        for split, i in jobs:
            scfg = cfg.splits[split]
            scene_id = f"{split}_{i:03d}"
            seed = scene_seed(cfg.seed, split, i)
            path = _scene_dir(out, scene_id)
            content = out / "episodes" / split / "content" / f"{scene_id}.json.gz"
            spec = _existing_scene(path, seed, gen)
            if spec is not None and content.is_file():
                episodes = read_episodes(content)
            else:
                rng = np.random.default_rng(seed)
                levels = featureless_levels(cfg, scfg, i, rng)
                spec = generate_scene(cfg.scenes, seed, scene_id, levels, robot_height=cfg.robot.height)
                grid = compute_occupancy(spec, cfg.robot.height, cfg.scenes.grid_resolution)
                episodes = sample_episodes(
                    grid,
                    scene_id,
                    scfg.episodes_per_scene,
                    cfg.episodes,
                    cfg.robot.radius,
                    seed=seed + 1,
                    id_prefix=f"{scene_id}-",
                )
                path.mkdir(parents=True, exist_ok=True)
                grid.save(path / "gt_map")
                ok, png = cv2.imencode(".png", _topdown(spec, grid, cfg.robot, episodes[0] if episodes else None))
                atomic_write_bytes(path / "topdown.png", png.tobytes())
                write_episodes(content, episodes)
                spec.dump(path / "scene.json")  # last: its presence marks the scene complete
            per_split[split].extend(episodes)
            levels_seen[split].append(spec.featureless)
            bar.advance(task)
    for split, episodes in per_split.items():
        write_episodes(out / "episodes" / split / f"{split}.json.gz", episodes)
        geo = [e.info.geodesic_distance for e in episodes]
        summary[split] = {
            "scenes": cfg.splits[split].scenes,
            "episodes": len(episodes),
            "geodesic_m": _stats(geo),
            "geodesic_histogram": _histogram(geo),
            "featureless_mean": {
                k: round(float(np.mean([lv[k] for lv in levels_seen[split]])), 3)
                for k in ("walls", "floor", "furniture")
            }
            if levels_seen[split]
            else {},
            "featureless_per_scene": levels_seen[split],
        }
    meta = {"name": cfg.name, "toolkit_version": __version__, "config": cfg.model_dump(mode="json"), "summary": summary}
    atomic_write_text(out / "dataset.json", json.dumps(meta, indent=1, sort_keys=True) + "\n")
    atomic_write_text(out / "summary.md", summary_markdown(cfg.name, summary))
    return out


def _stats(values: list[float]) -> dict:
    if not values:
        return {}
    a = np.asarray(values)
    return {"min": round(float(a.min()), 3), "mean": round(float(a.mean()), 3), "max": round(float(a.max()), 3)}


def _histogram(values: list[float], width: float = 2.0) -> dict[str, int]:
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


def load_split(dataset_dir: str | Path, split: str) -> tuple[list[PointNavEpisode], dict[str, Path]]:
    """Episodes of a split and the scene file of each scene they use."""
    dataset_dir = Path(dataset_dir)
    episodes = read_episodes(dataset_dir / "episodes" / split / f"{split}.json.gz")
    scenes = {e.scene_id: _scene_dir(dataset_dir, e.scene_id) / "scene.json" for e in episodes}
    return episodes, scenes
