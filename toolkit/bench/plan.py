"""``safenav bench plan``: A* time on a 400x400 (20 m at 5 cm) apartment map, and DWA decision time."""

from __future__ import annotations

import argparse
import math
import time
from pathlib import Path

import numpy as np

from toolkit.config import load_yaml_model
from toolkit.episodes.dataset import DatasetConfig, featureless_levels, scene_seed
from toolkit.planning.astar import astar, costs_from_map
from toolkit.planning.dwa import DWA
from toolkit.planning.local import LocalPlannerInput, NavMapView
from toolkit.planning.path import local_waypoint
from toolkit.robot import RobotConfig
from toolkit.scenes.generator import generate_scene
from toolkit.scenes.occupancy import compute_occupancy


def add_parser(sub) -> None:
    p = sub.add_parser("plan", help="A* median time on a 400x400 apartment map; DWA decision time")
    p.add_argument("--config", default="datasets/pointnav-safenav.yaml", help="dataset config of the apartment")
    p.add_argument("--queries", type=int, default=200)
    p.add_argument("--nav-steps", type=int, default=60, help="steps of the navigation loop to time (0: skip)")


def run(args: argparse.Namespace) -> dict:
    cfg = load_yaml_model(args.config, DatasetConfig)
    seed = scene_seed(cfg.seed, "train", 0)
    spec = generate_scene(
        cfg.scenes, seed, "train_000", featureless_levels(cfg, cfg.splits["train"], 0, np.random.default_rng(seed))
    )
    gt = compute_occupancy(spec, cfg.robot.height)
    grid = np.full((400, 400), -1, np.int8)  # the apartment in a 20 m x 20 m map, the rest unknown
    h, w = min(gt.shape[0], 400), min(gt.shape[1], 400)
    grid[:h, :w] = np.where(gt.occupied[:h, :w], 100, 0)
    robot = RobotConfig()
    cost = costs_from_map(grid, 0.05, robot.radius + 0.05)
    free = np.argwhere(np.isfinite(cost[:h, :w]) & (grid[:h, :w] == 0))
    rng = np.random.default_rng(0)
    astar(cost, tuple(free[0]), tuple(free[1]))  # JIT compilation
    times, found = [], 0
    for _ in range(args.queries):
        a, b = (tuple(free[i]) for i in rng.integers(len(free), size=2))
        t0 = time.perf_counter()
        total, path = astar(cost, a, b)
        times.append(time.perf_counter() - t0)
        found += path is not None
    dwa = DWA(robot)
    nav = NavMapView(grid, (gt.origin[0], gt.origin[1]), 0.05)
    dwa_times = []
    for _ in range(50):
        r, c = free[rng.integers(len(free))]
        x, y = gt.cell_to_world(r, c)
        yaw = float(rng.uniform(-math.pi, math.pi))
        wp = local_waypoint(None, x, y, yaw, (x + 0.5, y))
        t0 = time.perf_counter()
        dwa.act(LocalPlannerInput(obs={}, pose=(x, y, yaw), waypoint=wp, navmap=nav, velocity=(0.1, 0.0)))
        dwa_times.append(time.perf_counter() - t0)
    return {
        "benchmark": "plan",
        "grid": [400, 400],
        "resolution_m": 0.05,
        "queries": args.queries,
        "astar_median_ms": round(float(np.median(times)) * 1000, 3),
        "astar_p90_ms": round(float(np.percentile(times, 90)) * 1000, 3),
        "astar_target_ms": 5.0,
        "paths_found": found,
        "dwa_median_ms": round(float(np.median(dwa_times)) * 1000, 3),
        "dwa_samples": dwa.cfg.v_samples * dwa.cfg.omega_samples,
        "nav_loop_steps_per_s": _nav_loop_rate(args.nav_steps) if args.nav_steps else None,
        "nav_loop": "DWA + Nav-SLAM at 640x480, first test episode of datasets/demo.yaml",
    }


def _nav_loop_rate(steps: int) -> float:
    """Steps/s of the whole loop (render, SLAM, nav map, A*, DWA, env step) on a demo episode."""
    import tempfile

    from toolkit.generate import generate_dataset
    from toolkit.navigate import NavigateConfig, navigate

    demo = load_yaml_model("datasets/demo.yaml", DatasetConfig)
    with tempfile.TemporaryDirectory() as tmp:
        data = generate_dataset(demo, Path(tmp) / "demo")
        cfg = NavigateConfig(dataset=str(data), planner="dwa", max_episodes=1, out_dir=str(Path(tmp) / "nav"))
        cfg.env.max_episode_steps = steps
        return navigate(cfg)["steps_per_s"]
