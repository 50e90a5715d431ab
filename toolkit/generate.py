"""``safenav generate``: build a dataset of :mod:`toolkit.episodes.dataset` (its config and layout).

Each scene is one job (run on ``trackability.workers`` processes): the apartment and its ground-truth
map, the trackability map (rendered views; :mod:`toolkit.planning.trackability`), then the episodes,
whose start views are checked trackable by rendering them. It lives above the stages it combines
(scenes, episodes, sim, slam) so that none of them imports upwards.

Resumable: a scene whose ``scene.json`` matches the config and seed, whose trackability map carries the
expected key and whose episode file exists is kept; ``scene.json`` is written last.
"""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np

from toolkit import __version__
from toolkit.episodes.dataset import (
    SPLITS,
    DatasetConfig,
    existing_scene,
    featureless_levels,
    geodesic_histogram,
    geodesic_stats,
    scene_dir,
    scene_seed,
    summary_markdown,
    topdown_image,
)
from toolkit.episodes.episode import read_episodes, write_episodes
from toolkit.episodes.sampler import sample_episodes
from toolkit.errors import DataError
from toolkit.io import atomic_write_bytes, atomic_write_text, json_text
from toolkit.parallel import run_jobs
from toolkit.progress import progress
from toolkit.runlock import run_lock
from toolkit.scenes.generator import generate_scene
from toolkit.scenes.occupancy import compute_occupancy
from toolkit.scenes.trackability import FILE_NAME, TrackabilityMap
from toolkit.slam.config import ORBConfig

# a start whose predicted count is far below the threshold is not worth a render
_PREFILTER = 0.6


def _map_is_current(path: Path, spec, cfg: DatasetConfig, orb: ORBConfig) -> bool:
    from toolkit.planning.trackability import map_key

    try:
        TrackabilityMap.load(path / FILE_NAME, map_key(spec, cfg.robot, orb, cfg.trackability))
        return True
    except DataError:
        return False


def scene_job(cfg_json: dict, split: str, index: int, out: str) -> dict:
    """Make (or keep) one scene with its maps and episodes; returns its episodes and featureless levels."""
    cfg = DatasetConfig.model_validate(cfg_json)
    tcfg, orb = cfg.trackability, ORBConfig()
    out_dir = Path(out)
    scene_id = f"{split}_{index:03d}"
    seed = scene_seed(cfg.seed, split, index)
    path = scene_dir(out_dir, scene_id)
    content = out_dir / "episodes" / split / "content" / f"{scene_id}.json.gz"
    gen = cfg.scenes.model_dump(mode="json")
    spec = existing_scene(path, seed, gen)
    if spec is not None and content.is_file() and (not tcfg.enabled or _map_is_current(path, spec, cfg, orb)):
        return {
            "split": split,
            "episodes": [e.model_dump(mode="json") for e in read_episodes(content)],
            "featureless": spec.featureless,
            "index": index,
        }
    rng = np.random.default_rng(seed)
    levels = featureless_levels(cfg, cfg.splits[split], index, rng)
    spec = generate_scene(cfg.scenes, seed, scene_id, levels, robot_height=cfg.robot.height)
    grid = compute_occupancy(spec, cfg.robot.height, cfg.scenes.grid_resolution)
    path.mkdir(parents=True, exist_ok=True)
    grid.save(path / "gt_map")
    start_ok, probe = None, None
    if tcfg.enabled:
        from toolkit.planning.trackability import ViewProbe, load_or_build

        probe = ViewProbe(spec, cfg.robot, orb)
        tmap, _ = load_or_build(path, spec, grid, cfg.robot, orb, tcfg, probe)

        def start_ok(x: float, y: float, yaw: float) -> bool:  # the first view must be trackable
            if tmap.at(x, y, yaw) < _PREFILTER * tcfg.min_start_features:
                return False
            if probe.counts(x, y, yaw)[1] < tcfg.min_start_features:
                return False
            return tcfg.check_slam_turns == 0 or probe.slam_tracks_first_turns(x, y, yaw, tcfg.check_slam_turns)

    try:
        episodes = sample_episodes(
            grid,
            scene_id,
            cfg.splits[split].episodes_per_scene,
            cfg.episodes,
            cfg.robot.radius,
            seed=seed + 1,
            id_prefix=f"{scene_id}-",
            start_ok=start_ok,
        )
    finally:
        if probe is not None:
            probe.close()
    _, png = cv2.imencode(".png", topdown_image(spec, grid, cfg.robot, episodes[0] if episodes else None))
    atomic_write_bytes(path / "topdown.png", png.tobytes())
    write_episodes(content, episodes)
    spec.dump(path / "scene.json")  # last: its presence marks the scene complete
    return {
        "split": split,
        "episodes": [e.model_dump(mode="json") for e in episodes],
        "featureless": spec.featureless,
        "index": index,
    }


def generate_dataset(cfg: DatasetConfig, out: Path | None = None) -> Path:
    """Generate (or complete) the dataset of ``cfg`` under ``out`` (default ``cfg.output_dir``)."""
    out = Path(out or cfg.output_dir)
    with run_lock(out, "generate") as workers_lock:
        return _generate(cfg, out, workers_lock)


def _generate(cfg: DatasetConfig, out: Path, workers_lock: Path) -> Path:
    from toolkit.episodes.episode import PointNavEpisode

    jobs = [(s, i) for s in SPLITS if s in cfg.splits for i in range(cfg.splits[s].scenes)]
    results: dict[tuple[str, int], dict] = {}
    cfg_json = cfg.model_dump(mode="json")
    with progress() as bar:
        task = bar.add_task(f"generating {cfg.name}", total=len(jobs))

        def done(res: dict) -> None:
            results[(res["split"], res["index"])] = res
            bar.advance(task)

        workers = min(cfg.trackability.workers, len(jobs)) if cfg.trackability.enabled else 1
        args = [(cfg_json, s, i, str(out)) for s, i in jobs]
        run_jobs(scene_job, args, done, workers=workers, workers_lock=workers_lock)
    summary: dict[str, dict] = {}
    for split in cfg.splits:
        rows = [results[k] for k in sorted(results) if k[0] == split]
        episodes = [PointNavEpisode.model_validate(e) for r in rows for e in r["episodes"]]
        levels = [r["featureless"] for r in rows]
        # habitat-lab's layout: the episodes live in content/<scene>.json.gz; the top-level file lists no
        # episode (habitat's loader reads both, so every episode would appear twice) but names the scenes
        scene_ids = [f"{split}_{r['index']:03d}" for r in rows]
        write_episodes(out / "episodes" / split / f"{split}.json.gz", [], content_scenes=scene_ids)
        geo = [e.info.geodesic_distance for e in episodes]
        summary[split] = {
            "scenes": cfg.splits[split].scenes,
            "episodes": len(episodes),
            "geodesic_m": geodesic_stats(geo),
            "geodesic_histogram": geodesic_histogram(geo),
            "featureless_mean": {
                k: round(float(np.mean([lv[k] for lv in levels])), 3) for k in ("walls", "floor", "furniture")
            }
            if levels
            else {},
            "featureless_per_scene": levels,
        }
    meta = {"name": cfg.name, "toolkit_version": __version__, "config": cfg_json, "summary": summary}
    atomic_write_text(out / "dataset.json", json_text(meta, indent=1, sort_keys=True) + "\n")
    card = summary_markdown(cfg.name, summary)
    if cfg.trackability.enabled:
        card += trackability_markdown(out, [f"{s}_{i:03d}" for s, i in jobs])
    atomic_write_text(out / "summary.md", card)
    return out


TRACKABLE = 280  # Th_points: a view with fewer ORB features triggers tracking-failure avoidance


def trackability_markdown(out: Path, scene_ids: list[str]) -> str:
    """The card's trackability section: per scene the share of sampled views that are trackable, and the
    top-down figure (best and worst heading per position)."""
    lines = [
        "",
        "## Trackability",
        "",
        f"Share of sampled poses (position x heading) whose rendered view has at least {TRACKABLE} ORB features "
        "with depth (Th_points), and of positions where even the worst heading has. Figures: "
        "`scenes/<scene>/trackability.png` (left: best heading, right: worst; red few features, green many).",
        "",
        "| scene | sampled positions x headings | trackable views | positions trackable at every heading | figure |",
        "|---|---|---|---|---|",
    ]
    for scene_id in scene_ids:
        path = scene_dir(out, scene_id)
        try:
            tmap = TrackabilityMap.load(path / FILE_NAME)
        except DataError:
            continue
        views = tmap.n_depth[tmap.sampled]
        worst = views.min(axis=1)
        lines.append(
            f"| {scene_id} | {int(tmap.sampled.sum())} x {tmap.headings} | {float((views >= TRACKABLE).mean()):.2f} | "
            f"{float((worst >= TRACKABLE).mean()):.2f} | ![{scene_id}](scenes/{scene_id}/trackability.png) |"
        )
    return "\n".join(lines) + "\n"


def verify_generated(root: str | Path) -> list[str]:
    """Problems of a generated dataset: per scene a missing scene, ground-truth map or episode file, and a
    trackability map that is missing, corrupt or stale for the dataset's settings."""
    from toolkit.planning.trackability import map_key
    from toolkit.scenes.spec import SceneSpec

    root = Path(root)
    try:
        cfg = DatasetConfig.model_validate(json.loads((root / "dataset.json").read_text())["config"])
    except (OSError, ValueError, KeyError) as e:
        return [f"{root / 'dataset.json'} is missing or unreadable ({e}); rerun `safenav generate <config>`"]
    problems = []
    for split in SPLITS:
        for i in range(cfg.splits[split].scenes if split in cfg.splits else 0):
            scene_id = f"{split}_{i:03d}"
            path = scene_dir(root, scene_id)
            try:
                spec = SceneSpec.load(path / "scene.json")
            except DataError as e:
                problems.append(f"{scene_id}: {e}")
                continue
            for name in ("gt_map.npy", "gt_map.yaml"):
                if not (path / name).is_file():
                    problems.append(f"{scene_id}: missing {name}")
            if not (root / "episodes" / split / "content" / f"{scene_id}.json.gz").is_file():
                problems.append(f"{scene_id}: missing its episode file")
            if cfg.trackability.enabled:
                try:
                    TrackabilityMap.load(path / FILE_NAME, map_key(spec, cfg.robot, ORBConfig(), cfg.trackability))
                except DataError as e:
                    problems.append(f"{scene_id}: {e}")
    return problems
