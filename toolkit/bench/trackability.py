"""``safenav bench trackability``: what a scene's trackability map costs, and how well it predicts what
the SLAM sees.

Builds one scene's map (views, seconds, ms per view), then records Safe-expert episodes with Nav-SLAM
and expert labels and compares, frame by frame, the map's prediction at the ground-truth pose with the
ORB features with depth that the SLAM's extractor found in the frame: Pearson correlation, median
absolute error, and how often both agree on "trackable" (at least ``--threshold`` features).
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path


def add_parser(sub) -> None:
    p = sub.add_parser("trackability", help="map cost per scene; map prediction vs the SLAM's ORB count")
    p.add_argument("--dataset", default="data/demo", help="a generated dataset with trackability maps")
    p.add_argument("--split", default="test")
    p.add_argument("--episodes", type=int, default=4, help="Safe-expert episodes recorded with Nav-SLAM")
    p.add_argument("--threshold", type=int, default=280, help="features that count as trackable (Th_points)")
    p.add_argument("--workers", type=int, default=2)


def agreement(predicted, actual, threshold: float) -> dict:
    """Correlation, median absolute error and trackable/untrackable agreement of two count series."""
    import numpy as np

    p, a = np.asarray(predicted, float), np.asarray(actual, float)
    ok = np.isfinite(p) & np.isfinite(a)
    p, a = p[ok], a[ok]
    corr = float(np.corrcoef(p, a)[0, 1]) if len(p) > 2 and p.std() > 0 and a.std() > 0 else float("nan")
    return {
        "frames": int(len(p)),
        "pearson_r": round(corr, 3),
        "median_abs_error": round(float(np.median(np.abs(p - a))), 1) if len(p) else float("nan"),
        "trackable_agreement": round(float(np.mean((p >= threshold) == (a >= threshold))), 3) if len(p) else 0.0,
        "untrackable_frames": int((a < threshold).sum()),
    }


def run(args: argparse.Namespace) -> dict:
    import json

    import pandas as pd

    from toolkit.episodes.dataset import load_split
    from toolkit.planning.trackability import build_trackability
    from toolkit.record.recorder import RecordConfig, record
    from toolkit.robot import RobotConfig
    from toolkit.scenes.occupancy import OccupancyGrid
    from toolkit.scenes.spec import SceneSpec
    from toolkit.scenes.trackability import TrackabilityConfig
    from toolkit.slam.config import ORBConfig

    dataset = Path(args.dataset)
    meta = json.loads((dataset / "dataset.json").read_text())["config"]
    tcfg = TrackabilityConfig.model_validate(meta.get("trackability", {}))
    robot = RobotConfig.model_validate(meta.get("robot", {}))
    episodes, scenes = load_split(dataset, args.split)
    scene_id = episodes[0].scene_id
    spec = SceneSpec.load(scenes[scene_id])
    grid = OccupancyGrid.load(Path(scenes[scene_id]).parent / "gt_map")
    _, cost = build_trackability(spec, grid, robot, ORBConfig(), tcfg)
    result: dict = {
        "benchmark": "trackability",
        "scene": scene_id,
        "grid": f"{tcfg.resolution} m x {tcfg.headings} headings",
        "views": cost["views"],
        "build_seconds": cost["seconds"],
        "ms_per_view": round(1000 * cost["seconds"] / max(cost["views"], 1), 1),
    }
    with tempfile.TemporaryDirectory() as tmp:
        cfg = RecordConfig(
            name="bench-trackability",
            dataset=str(dataset),
            split=args.split,
            max_episodes=args.episodes,
            output_dir=tmp,
            planner="expert",
            labels="expert",
            slam=True,
            workers=args.workers,
            episodes_per_job=1,
        )
        t0 = time.perf_counter()
        record(cfg)
        frames = pd.concat([pd.read_parquet(p) for p in sorted(Path(tmp).glob("episodes/*/frames.parquet"))])
        result["record_seconds"] = round(time.perf_counter() - t0, 1)
    result.update(agreement(frames["trackability_predicted"], frames["n_features_depth"], args.threshold))
    result["threshold"] = args.threshold
    return result
