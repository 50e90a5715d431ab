"""PointGoal episode sampling following habitat-lab's ``generate_pointnav_episode`` rules.

Start and goal lie on cells where the robot fits (clearance > radius + margin) in the same
connected region; the geodesic distance lies in ``[min_geodesic, max_geodesic]``; an episode whose
geodesic/Euclidean ratio is below ``min_ratio`` is kept only with habitat's probability
``20 (ratio - 0.98)^2``; the start yaw is uniform.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
from pydantic import Field

from toolkit.config import StrictModel
from toolkit.episodes.episode import EpisodeInfo, Goal, PointNavEpisode
from toolkit.episodes.geodesic import GridGraph, polyline_length, shortest_path
from toolkit.errors import SafeNavError
from toolkit.geometry import yaw_to_quat_xyzw
from toolkit.scenes.occupancy import OccupancyGrid


class EpisodeSamplerConfig(StrictModel):
    """habitat-lab's PointNav episode rules."""

    min_geodesic: float = Field(1.0, gt=0, description="m")
    max_geodesic: float = Field(30.0, gt=0, description="m")
    min_ratio: float = Field(1.1, ge=1.0, description="geodesic / Euclidean below which an episode is 'easy'")
    goal_radius: float = Field(0.2, gt=0, description="success radius, m (paper: 0.2)")
    clearance_margin: float = Field(0.05, ge=0, description="extra free space around the robot at start/goal, m")
    retries: int = Field(200, ge=1, le=100000, description="sampling attempts per episode")


START_YAW_TRIES = 8


class SamplingError(SafeNavError):
    """Too few valid episodes in a scene; widen the distance bounds or use bigger scenes."""


def _easy_keep_probability(ratio: float) -> float:
    return 20.0 * (ratio - 0.98) ** 2  # habitat-lab's _ratio_sample_rate


def sample_episodes(
    grid: OccupancyGrid,
    scene_id: str,
    n: int,
    cfg: EpisodeSamplerConfig,
    robot_radius: float,
    seed: int,
    id_prefix: str = "",
    start_ok: Callable[[float, float, float], bool] | None = None,
) -> list[PointNavEpisode]:
    """Sample ``n`` episodes in one scene; deterministic in ``seed``.

    ``start_ok(x, y, yaw)``, when given, accepts a start pose (e.g. its first view is trackable): up to
    ``START_YAW_TRIES`` headings are drawn for a start position before another position is drawn."""
    rng = np.random.default_rng(seed)
    graph = GridGraph.from_mask(grid.navigable(robot_radius))
    spawn = np.argwhere(grid.navigable(robot_radius + cfg.clearance_margin))
    if len(spawn) == 0:
        raise SamplingError(f"{scene_id}: no cell has {robot_radius + cfg.clearance_margin:.2f} m clearance")
    res = grid.resolution
    episodes: list[PointNavEpisode] = []
    attempts = 0
    while len(episodes) < n:
        attempts += 1
        if attempts > cfg.retries * n:
            raise SamplingError(
                f"{scene_id}: found {len(episodes)} of {n} episodes in {attempts - 1} tries; "
                f"relax min_geodesic/max_geodesic ({cfg.min_geodesic}-{cfg.max_geodesic} m)"
            )
        start = tuple(int(v) for v in spawn[rng.integers(len(spawn))])
        dist, pred = graph.distances_from(start)
        octile = dist[spawn[:, 0], spawn[:, 1]] * res
        ok = np.isfinite(octile) & (octile >= cfg.min_geodesic) & (octile <= cfg.max_geodesic * 1.09)
        if not ok.any():
            continue
        goal = tuple(int(v) for v in spawn[rng.choice(np.flatnonzero(ok))])
        path = shortest_path(graph, start, goal, pred)
        if path is None:
            continue
        geodesic = polyline_length(np.array(path)) * res
        sx, sy = grid.cell_to_world(*start)
        gx, gy = grid.cell_to_world(*goal)
        euclid = math.hypot(gx - sx, gy - sy)
        if not cfg.min_geodesic <= geodesic <= cfg.max_geodesic or euclid <= 0:
            continue
        geodesic = max(geodesic, euclid)
        ratio = geodesic / euclid
        if ratio < cfg.min_ratio and rng.random() > _easy_keep_probability(ratio):
            continue
        yaw = float(rng.uniform(-math.pi, math.pi))
        if start_ok is not None:
            for _ in range(START_YAW_TRIES - 1):
                if start_ok(float(sx), float(sy), yaw):
                    break
                yaw = float(rng.uniform(-math.pi, math.pi))
            else:
                if not start_ok(float(sx), float(sy), yaw):
                    continue
        episodes.append(
            PointNavEpisode(
                episode_id=f"{id_prefix}{len(episodes)}",
                scene_id=scene_id,
                start_position=(round(float(sx), 4), round(float(sy), 4), 0.0),
                start_rotation=tuple(yaw_to_quat_xyzw(yaw)),
                goals=[Goal(position=(round(float(gx), 4), round(float(gy), 4), 0.0), radius=cfg.goal_radius)],
                info=EpisodeInfo(
                    geodesic_distance=round(geodesic, 4),
                    euclidean_distance=round(euclid, 4),
                    geodesic_to_euclidean_ratio=round(ratio, 4),
                ),
            )
        )
    return episodes
