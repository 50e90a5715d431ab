"""Episodes moved to start next to an obstacle, facing it: the states where collision avoidance acts.

A learner's collisions start where its demonstrations seldom go: a wall or a table leg a few
centimetres ahead or beside the body, reached at an angle the expert's own route never takes (the
clones of docs/policies.md collided at median step 37, in collision avoidance). Recording the label
driver from such starts gives each mode's expert labels there (DART and DAgger perturb the route; this
perturbs the start). Each episode keeps its goal; its start is drawn among the cells whose gap between
body and nearest obstacle lies in ``gap_m`` and that reach the goal, with a heading within
``facing_deg`` of the direction to that obstacle; the geodesic distance is recomputed.
"""

from __future__ import annotations

import math
import zlib

import numpy as np
from pydantic import Field, model_validator

from toolkit.config import StrictModel
from toolkit.episodes.episode import EpisodeInfo, PointNavEpisode
from toolkit.episodes.geodesic import GridGraph, polyline_length, shortest_path
from toolkit.errors import DataError
from toolkit.geometry import yaw_to_quat_xyzw
from toolkit.scenes.occupancy import OccupancyGrid

ID_SUFFIX = "-near"


class NearStartsConfig(StrictModel):
    """Where the moved starts lie and which way they face."""

    gap_m: tuple[float, float] = Field(
        (0.03, 0.25), description="free space between the body and the nearest obstacle at the start, m (min, max)"
    )
    facing_deg: float = Field(
        90.0, ge=0.0, le=180.0, description="the start heading lies within this of the direction to that obstacle"
    )
    retries: int = Field(50, ge=1, le=10000, description="start cells drawn per episode before giving up")

    @model_validator(mode="after")
    def _ordered(self) -> NearStartsConfig:
        lo, hi = self.gap_m
        if not 0.0 < lo < hi:
            raise ValueError(f"gap_m must be (min, max) with 0 < min < max, got {self.gap_m}")
        return self


def _episode_seed(seed: int, episode_id: str) -> int:
    return (seed * 1_000_003 + zlib.crc32(episode_id.encode())) % 2**32


def near_obstacle_episodes(
    grid: OccupancyGrid, episodes: list[PointNavEpisode], cfg: NearStartsConfig, robot_radius: float, seed: int = 0
) -> list[PointNavEpisode]:
    """The episodes (of the one scene of ``grid``) with their starts moved next to obstacles; ids get
    ``-near``. Deterministic in ``seed`` and each episode's id."""
    lo, hi = cfg.gap_m
    band = grid.navigable(robot_radius + lo) & ~grid.navigable(robot_radius + hi)
    cells = np.argwhere(band)
    if len(cells) == 0:
        raise DataError(f"no cell lies {lo}-{hi} m from an obstacle in this scene: widen near_obstacle_starts.gap_m")
    graph = GridGraph.from_mask(grid.navigable(robot_radius))
    # the clearance falls fastest toward the nearest obstacle: its gradient points away from it
    g_rows, g_cols = np.gradient(grid.clearance)
    out = []
    for ep in episodes:
        rng = np.random.default_rng(_episode_seed(seed, ep.episode_id))
        gx, gy = ep.goal.position[:2]
        goal_cell = grid.world_to_cell(gx, gy)
        for _ in range(cfg.retries):
            r, c = (int(v) for v in cells[rng.integers(len(cells))])
            path = shortest_path(graph, (r, c), goal_cell)
            if path is None or len(path) < 2:
                continue
            sx, sy = (float(v) for v in grid.cell_to_world(r, c))
            toward = math.atan2(-g_rows[r, c], -g_cols[r, c])
            yaw = toward + math.radians(float(rng.uniform(-cfg.facing_deg, cfg.facing_deg)))
            yaw = math.atan2(math.sin(yaw), math.cos(yaw))
            euclid = math.hypot(gx - sx, gy - sy)
            geodesic = max(polyline_length(np.array(path)) * grid.resolution, euclid)
            out.append(
                ep.model_copy(
                    update={
                        "episode_id": ep.episode_id + ID_SUFFIX,
                        "start_position": (round(sx, 4), round(sy, 4), 0.0),
                        "start_rotation": tuple(yaw_to_quat_xyzw(yaw)),
                        "info": EpisodeInfo(
                            geodesic_distance=round(geodesic, 4),
                            euclidean_distance=round(euclid, 4),
                            moved_from=list(ep.start_position),
                        ),
                    }
                )
            )
            break
        else:
            raise DataError(
                f"{ep.episode_id}: no start {lo}-{hi} m from an obstacle reaches its goal in {cfg.retries} draws; "
                "widen near_obstacle_starts.gap_m or raise its retries"
            )
    return out
