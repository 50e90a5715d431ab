"""The navigation loop (``safenav navigate CONFIG``): SLAM -> nav map -> A* -> waypoint -> local planner -> env.

Everything the planner sees is in the robot's *map frame*: the base frame at the episode start (z up),
where the goal is given relative to the start pose, as in PointGoal. The SLAM starts at the camera's
mounting pose in that frame, so its nav map has z up and the floor at 0. Only the metrics (and the
oracle, which is an upper bound by definition) read ground truth.

An episode ends on success (the base within the goal radius; no STOP action), a collision, a tracking
failure (the SLAM reports LOST) or the step limit.
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
from pydantic import Field

from toolkit.config import StrictModel
from toolkit.episodes.dataset import load_split
from toolkit.episodes.episode import PointNavEpisode
from toolkit.errors import ConfigError
from toolkit.geometry import T_world_camera_from_base, se2_to_matrix
from toolkit.io import atomic_write_text
from toolkit.planning.astar import plan_on_map
from toolkit.planning.dwa import DWA, DWAConfig
from toolkit.planning.local import LocalPlannerInput, NavMapView
from toolkit.planning.oracle import Oracle
from toolkit.planning.path import local_waypoint
from toolkit.progress import progress
from toolkit.scenes.spec import SceneSpec
from toolkit.sim.env import EnvConfig, make_env
from toolkit.slam.camera import PinholeCamera
from toolkit.slam.config import SlamConfig
from toolkit.slam.system import NavSLAM, TrackingState


class NavigateConfig(StrictModel):
    """One evaluation-style run of a local planner over the episodes of a dataset split."""

    dataset: str = Field(description="a generated dataset folder (safenav generate)")
    split: str = "test"
    max_episodes: int | None = Field(None, ge=1)
    planner: str = Field("dwa", pattern="^(dwa|oracle)$")
    pose: str = Field(
        "slam",
        pattern="^(slam|ground_truth)$",
        description="slam: pose and tracking failure from Nav-SLAM; ground_truth: for ablations",
    )
    out_dir: str = "out/navigate"
    env: EnvConfig = EnvConfig()
    slam: SlamConfig = SlamConfig()
    dwa: DWAConfig = DWAConfig()
    inflation_margin: float = Field(0.05, ge=0, description="A* inflation beyond the robot radius, m")
    unknown_cost: float = Field(2.0, ge=1, description="A* cost of an unknown cell")


@dataclass
class EpisodeOutcome:
    episode_id: str
    scene_id: str
    outcome: str  # success | collision | tracking_failure | timeout
    success: bool
    steps: int
    path_length: float
    geodesic_distance: float
    spl: float
    final_distance: float
    lost_frames: int
    seconds: float


def _map_frame(episode: PointNavEpisode) -> tuple[np.ndarray, np.ndarray]:
    """T_world_map (the start base frame) and the goal in the map frame."""
    T_world_map = se2_to_matrix(*episode.start_position[:2], episode.start_yaw)
    goal = np.linalg.inv(T_world_map) @ np.array([*episode.goal.position[:2], 0.0, 1.0])
    return T_world_map, goal[:2]


def _yaw(T: np.ndarray) -> float:
    return math.atan2(T[1, 0], T[0, 0])


def _crop(navmap, *points, pad_m: float = 1.5) -> NavMapView:
    """The part of the (40 m) nav map that holds the observed cells and the given points, plus a pad:
    distance transforms and A* then work on a few hundred cells a side instead of 800."""
    grid, res, (ox, oy) = navmap.grid, navmap.cfg.resolution, navmap.origin
    rows, cols = np.nonzero(grid != -1)
    pts = np.array(points, float)
    pr, pc = ((pts[:, 1] - oy) / res).astype(int), ((pts[:, 0] - ox) / res).astype(int)
    pad = int(pad_m / res)
    r0 = max(min(rows.min(initial=pr.min()), pr.min()) - pad, 0)
    r1 = min(max(rows.max(initial=pr.max()), pr.max()) + pad + 1, grid.shape[0])
    c0 = max(min(cols.min(initial=pc.min()), pc.min()) - pad, 0)
    c1 = min(max(cols.max(initial=pc.max()), pc.max()) + pad + 1, grid.shape[1])
    return NavMapView(grid[r0:r1, c0:c1], (ox + c0 * res, oy + r0 * res), res)


def run_episode(env, episode_index: int, cfg: NavigateConfig) -> EpisodeOutcome:
    base = env.unwrapped
    obs, info = env.reset(options={"episode_index": episode_index})
    ep = base.episode
    robot = cfg.env.robot
    T_world_map, goal_map = _map_frame(ep)
    T_base_camera = T_world_camera_from_base(np.eye(4), robot.camera.mount_height)
    K = robot.camera.intrinsic_opencv
    camera = PinholeCamera(K[0, 0], K[1, 1], K[0, 2], K[1, 2], robot.camera.width, robot.camera.height)
    slam = NavSLAM(camera, cfg.slam, T_world_camera0=T_base_camera) if cfg.pose == "slam" else None
    planner = DWA(robot, cfg.dwa) if cfg.planner == "dwa" else None
    oracle = Oracle(base.gt_map, robot, ep.goal.position[:2], base.collision_world) if cfg.planner == "oracle" else None
    velocity, lost, t0, outcome = (0.0, 0.0), 0, time.perf_counter(), "timeout"
    for step in range(cfg.env.max_episode_steps):
        result = None
        if slam is not None:
            result = slam.track(obs["rgb"], obs["depth"], step * robot.action_duration)
            lost += result.state != TrackingState.OK
            if result.state == TrackingState.LOST:
                outcome = "tracking_failure"
                break
            T_map_base = result.T_world_camera @ np.linalg.inv(T_base_camera)
        else:
            T_map_base = np.linalg.inv(T_world_map) @ info["T_world_base"]
        x, y, yaw = T_map_base[0, 3], T_map_base[1, 3], _yaw(T_map_base)
        if oracle is not None:  # the upper bound reads ground truth by design
            action = int(oracle.act(base.pose.x, base.pose.y, base.pose.yaw))
        else:
            nav = None
            path = None
            if slam is not None and slam.navmap is not None:
                nav = _crop(slam.navmap, (x, y), goal_map)
                plan = plan_on_map(  # one distance transform per step, shared with DWA through nav.clearance
                    nav.grid,
                    nav.origin,
                    nav.resolution,
                    (x, y),
                    goal_map,
                    robot.radius + cfg.inflation_margin,
                    cfg.unknown_cost,
                    clearance=nav.clearance,
                )
                path = plan.path
            wp = local_waypoint(path, x, y, yaw, goal_map)
            velocity = planner.act(LocalPlannerInput(obs, (x, y, yaw), wp, nav, result, velocity))
            action = np.array(velocity, np.float32)
        obs, _, terminated, truncated, info = env.step(action)
        if terminated or truncated:
            outcome = "success" if info["success"] else "collision" if info["collision"] else "timeout"
            break
    steps = int(info["elapsed_steps"]) if "elapsed_steps" in info else step + 1
    p, geo = float(info["path_length"]), ep.info.geodesic_distance
    success = outcome == "success"
    return EpisodeOutcome(
        ep.episode_id,
        ep.scene_id,
        outcome,
        success,
        steps,
        round(p, 4),
        geo,
        round(geo / max(p, geo), 4) if success else 0.0,  # eq. (25)
        round(float(info["distance_to_goal"]), 4),
        lost,
        round(time.perf_counter() - t0, 2),
    )


def navigate(cfg: NavigateConfig) -> dict:
    if cfg.planner == "dwa" and cfg.env.action_mode != "velocity":
        cfg = cfg.model_copy(update={"env": cfg.env.model_copy(update={"action_mode": "velocity"})})
    if cfg.planner == "oracle" and cfg.env.action_mode != "discrete":
        raise ConfigError("planner 'oracle' drives the discrete actions: set env.action_mode: discrete")
    episodes, scenes = load_split(cfg.dataset, cfg.split)
    episodes = episodes[: cfg.max_episodes] if cfg.max_episodes else episodes
    out = Path(cfg.out_dir)
    out.mkdir(parents=True, exist_ok=True)
    outcomes: list[EpisodeOutcome] = []
    by_scene: dict[str, list[PointNavEpisode]] = {}
    for e in episodes:
        by_scene.setdefault(e.scene_id, []).append(e)
    with progress() as bar:
        task = bar.add_task(f"navigate ({cfg.planner}, {cfg.pose})", total=len(episodes))
        for scene_id, eps in by_scene.items():
            env = make_env(SceneSpec.load(scenes[scene_id]), eps, config=cfg.env)
            for i in range(len(eps)):
                outcomes.append(run_episode(env, i, cfg))
                bar.advance(task)
            env.close()
    n = max(len(outcomes), 1)
    summary = {
        "planner": cfg.planner,
        "pose": cfg.pose,
        "episodes": len(outcomes),
        "success_rate": round(sum(o.success for o in outcomes) / n, 4),
        "spl": round(sum(o.spl for o in outcomes) / n, 4),
        "collision_rate": round(sum(o.outcome == "collision" for o in outcomes) / n, 4),
        "tracking_failure_rate": round(sum(o.outcome == "tracking_failure" for o in outcomes) / n, 4),
        "steps_per_s": round(sum(o.steps for o in outcomes) / max(sum(o.seconds for o in outcomes), 1e-9), 2),
    }
    atomic_write_text(out / "episodes.jsonl", "".join(json.dumps(asdict(o), sort_keys=True) + "\n" for o in outcomes))
    atomic_write_text(out / "summary.json", json.dumps(summary, indent=1, sort_keys=True) + "\n")
    return summary
