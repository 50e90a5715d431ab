"""The demo: build a generated scene in the env, drive the oracle, and write what the robot saw."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from toolkit.episodes.dataset import load_split
from toolkit.errors import DataError
from toolkit.images import depth_to_color, write_png
from toolkit.io import atomic_write_text, json_text
from toolkit.planning.oracle import Oracle
from toolkit.progress import progress
from toolkit.scenes.spec import SceneSpec
from toolkit.scenes.topdown import TopDown
from toolkit.sim.env import make_env


def run_demo(dataset: Path, out: Path, steps: int = 150, split: str = "test") -> Path:
    """Drive the first episode of ``split`` for at most ``steps`` steps; write PNGs and a summary."""
    if not (dataset / "dataset.json").is_file():
        raise DataError(f"no dataset at {dataset}; run `safenav generate datasets/demo.yaml` first")
    episodes, scenes = load_split(dataset, split)
    episode = episodes[0]
    spec = SceneSpec.load(scenes[episode.scene_id])
    env = make_env(spec, [episode])
    base = env.unwrapped
    obs, info = env.reset(seed=0, options={"episode_index": 0})
    oracle = Oracle(base.gt_map, base.cfg.robot, episode.goal.position[:2], base.collision_world)
    out.mkdir(parents=True, exist_ok=True)
    trajectory = [(base.pose.x, base.pose.y)]
    frames = []
    with progress() as bar:
        task = bar.add_task(f"demo {episode.episode_id}", total=steps + 1)
        for t in range(steps + 1):
            bar.advance(task)
            if t % 10 == 0:
                write_png(out / f"rgb_{t:03d}.png", obs["rgb"])
                write_png(out / f"depth_{t:03d}.png", depth_to_color(obs["depth"]))
                frames.append(np.concatenate([obs["rgb"], depth_to_color(obs["depth"])], axis=1))
            if t == steps:
                break
            action = int(oracle.act(base.pose.x, base.pose.y, base.pose.yaw))
            obs, _, terminated, truncated, info = env.step(action)
            trajectory.append((base.pose.x, base.pose.y))
            if terminated or truncated:
                break
    write_png(out / "frames.png", np.concatenate(frames[:4], axis=0))
    view = TopDown(spec, base.gt_map, base.cfg.robot.height)
    view.polyline(oracle.path(*episode.start_position[:2]), (200, 80, 30))
    view.polyline(np.array(trajectory), (30, 140, 30), thickness=3)
    view.pose(*episode.start_position[:2], episode.start_yaw, (40, 160, 40))
    view.marker(*episode.goal.position[:2], (40, 40, 220))
    view.label(f"{spec.scene_id} ep {episode.episode_id}: blue = geodesic path, green = driven")
    import cv2

    write_png(out / "topdown.png", cv2.cvtColor(view.image, cv2.COLOR_BGR2RGB))
    summary = {
        "scene_id": spec.scene_id,
        "episode_id": episode.episode_id,
        "steps": len(trajectory) - 1,
        "success": bool(info["success"]),
        "collision": bool(info["collision"]),
        "distance_to_goal_m": round(float(info["distance_to_goal"]), 3),
        "path_length_m": round(float(info["path_length"]), 3),
        "geodesic_distance_m": episode.info.geodesic_distance,
    }
    atomic_write_text(out / "summary.json", json_text(summary, indent=1) + "\n")
    print(json_text(summary))
    env.close()
    return out
