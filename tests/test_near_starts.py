"""Episodes moved to start next to an obstacle, facing it (toolkit.episodes.near_starts)."""

import math

import numpy as np
import pytest

from toolkit.episodes.geodesic import GridGraph
from toolkit.episodes.near_starts import NearStartsConfig, near_obstacle_episodes
from toolkit.episodes.sampler import EpisodeSamplerConfig, sample_episodes
from toolkit.errors import DataError
from toolkit.scenes.generator import FeaturelessLevels, SceneGenConfig, generate_scene
from toolkit.scenes.occupancy import compute_occupancy

RADIUS = 0.18


@pytest.fixture(scope="module")
def grid_and_episodes():
    spec = generate_scene(SceneGenConfig(), 7, "s7", FeaturelessLevels(0.3, 0.3, 0.3))
    grid = compute_occupancy(spec, 0.55)
    return grid, sample_episodes(grid, "s7", 12, EpisodeSamplerConfig(), RADIUS, seed=5)


def _obstacle_bearings(grid, x: float, y: float, reach: float) -> np.ndarray:
    """Bearings (rad) at which an occupied cell lies within ``reach`` of (x, y), by a ray scan."""
    out = []
    for b in np.linspace(-math.pi, math.pi, 360, endpoint=False):
        for d in np.arange(0.0, reach, grid.resolution / 2):
            if grid.clearance_at(x + d * math.cos(b), y + d * math.sin(b)) <= 0.0:
                out.append(b)
                break
    return np.array(out)


def test_moved_starts_lie_in_the_gap_band_reach_their_goal_and_keep_it(grid_and_episodes):
    grid, episodes = grid_and_episodes
    cfg = NearStartsConfig(gap_m=(0.03, 0.2))
    moved = near_obstacle_episodes(grid, episodes, cfg, RADIUS, seed=1)
    graph = GridGraph.from_mask(grid.navigable(RADIUS))
    assert len(moved) == len(episodes)
    for src, ep in zip(episodes, moved, strict=True):
        assert ep.episode_id == src.episode_id + "-near" and ep.goals == src.goals
        x, y = ep.start_position[:2]
        assert RADIUS + 0.03 < grid.clearance_at(x, y) <= RADIUS + 0.2
        dist, _ = graph.distances_from(grid.world_to_cell(x, y))
        assert np.isfinite(dist[grid.world_to_cell(*ep.goal.position[:2])])
        assert ep.info.geodesic_distance >= ep.info.euclidean_distance - 1e-6
        assert ep.start_position != src.start_position


def test_a_start_faces_its_nearest_obstacle_within_facing_deg(grid_and_episodes):
    grid, episodes = grid_and_episodes
    moved = near_obstacle_episodes(grid, episodes, NearStartsConfig(gap_m=(0.03, 0.2), facing_deg=0.0), RADIUS)
    for ep in moved:
        x, y = ep.start_position[:2]
        bearings = _obstacle_bearings(grid, x, y, grid.clearance_at(x, y) + 2 * grid.resolution)
        off = np.abs(np.angle(np.exp(1j * (bearings - ep.start_yaw))))
        assert len(bearings) and off.min() < math.radians(25), ep.episode_id


def test_moved_starts_are_deterministic_and_seeded(grid_and_episodes):
    grid, episodes = grid_and_episodes
    cfg = NearStartsConfig()
    a = near_obstacle_episodes(grid, episodes, cfg, RADIUS, seed=3)
    b = near_obstacle_episodes(grid, episodes, cfg, RADIUS, seed=3)
    c = near_obstacle_episodes(grid, episodes, cfg, RADIUS, seed=4)
    assert [e.model_dump() for e in a] == [e.model_dump() for e in b]
    assert [e.start_position for e in a] != [e.start_position for e in c]


def test_a_band_no_cell_lies_in_and_a_bad_band_are_clear_errors(grid_and_episodes):
    grid, episodes = grid_and_episodes
    with pytest.raises(DataError, match="widen near_obstacle_starts.gap_m"):
        near_obstacle_episodes(grid, episodes, NearStartsConfig(gap_m=(30.0, 40.0)), RADIUS)
    with pytest.raises(ValueError, match="0 < min < max"):
        NearStartsConfig(gap_m=(0.2, 0.1))
