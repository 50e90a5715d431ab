import gzip
import json
import math
from pathlib import Path

import numpy as np
import pytest

from toolkit.episodes.episode import read_episodes, write_episodes
from toolkit.episodes.geodesic import GridGraph, polyline_length, shortest_path
from toolkit.episodes.sampler import EpisodeSamplerConfig, sample_episodes
from toolkit.errors import DataError
from toolkit.scenes.generator import FeaturelessLevels, SceneGenConfig, generate_scene
from toolkit.scenes.occupancy import compute_occupancy


@pytest.fixture(scope="module")
def scene_and_grid():
    spec = generate_scene(SceneGenConfig(), 7, "s7", FeaturelessLevels(0.3, 0.3, 0.3))
    return spec, compute_occupancy(spec, 0.55)


def test_episodes_are_deterministic(scene_and_grid):
    _, grid = scene_and_grid
    cfg = EpisodeSamplerConfig()
    a = sample_episodes(grid, "s7", 6, cfg, 0.18, seed=3)
    b = sample_episodes(grid, "s7", 6, cfg, 0.18, seed=3)
    assert [e.model_dump() for e in a] == [e.model_dump() for e in b]


def test_episodes_are_valid(scene_and_grid):
    _, grid = scene_and_grid
    cfg = EpisodeSamplerConfig(min_geodesic=1.0, max_geodesic=30.0)
    graph = GridGraph.from_mask(grid.navigable(0.18))
    for e in sample_episodes(grid, "s7", 10, cfg, 0.18, seed=1):
        for p in (e.start_position, e.goal.position):
            assert grid.clearance_at(p[0], p[1]) > 0.18 + cfg.clearance_margin - 0.05
        start = grid.world_to_cell(*e.start_position[:2])
        goal = grid.world_to_cell(*e.goal.position[:2])
        dist, _ = graph.distances_from(start)
        assert np.isfinite(dist[goal])  # reachable
        assert e.info.geodesic_distance >= e.info.euclidean_distance - 1e-6
        assert cfg.min_geodesic <= e.info.geodesic_distance <= cfg.max_geodesic
        assert e.goal.radius == 0.2
        assert abs(math.sqrt(sum(q * q for q in e.start_rotation)) - 1) < 1e-6


def test_most_episodes_are_not_straight_lines(scene_and_grid):
    _, grid = scene_and_grid
    eps = sample_episodes(grid, "s7", 20, EpisodeSamplerConfig(), 0.18, seed=2)
    ratios = [e.info.geodesic_distance / e.info.euclidean_distance for e in eps]
    assert np.mean(np.array(ratios) >= 1.1) > 0.6


def test_string_pulled_length_is_euclidean_in_open_space():
    mask = np.ones((60, 80), bool)
    graph = GridGraph.from_mask(mask)
    path = shortest_path(graph, (5, 5), (50, 70))
    assert polyline_length(np.array(path)) == pytest.approx(math.hypot(45, 65), rel=1e-6)
    dist, _ = graph.distances_from((5, 5))
    assert dist[50, 70] > math.hypot(45, 65) * 1.05  # the octile metric alone overestimates


def test_path_goes_around_a_wall():
    mask = np.ones((40, 40), bool)
    mask[5:40, 20] = False  # a wall with a gap at the top rows 0..4
    path = shortest_path(GridGraph.from_mask(mask), (35, 10), (35, 30))
    assert min(r for r, _ in path) <= 4
    assert polyline_length(np.array(path)) > 20 * 2


def test_file_roundtrip_and_frame_is_checked(tmp_path, scene_and_grid):
    _, grid = scene_and_grid
    eps = sample_episodes(grid, "s7", 3, EpisodeSamplerConfig(), 0.18, seed=0)
    p = write_episodes(tmp_path / "e.json.gz", eps)
    assert [e.model_dump() for e in read_episodes(p)] == [e.model_dump() for e in eps]
    doc = json.loads(gzip.decompress(p.read_bytes()))
    assert doc["coordinate_frame"]["up"] == "z" and set(doc["episodes"][0]) >= {
        "episode_id",
        "scene_id",
        "start_position",
        "start_rotation",
        "goals",
        "info",
    }
    doc["coordinate_frame"] = {"up": "y"}
    (tmp_path / "y.json.gz").write_bytes(gzip.compress(json.dumps(doc).encode()))
    with pytest.raises(DataError, match="coordinate_frame"):
        read_episodes(tmp_path / "y.json.gz")


def test_corrupt_and_invalid_files_are_detected(tmp_path, scene_and_grid):
    _, grid = scene_and_grid
    p = write_episodes(tmp_path / "e.json.gz", sample_episodes(grid, "s7", 2, EpisodeSamplerConfig(), 0.18, seed=0))
    data = bytearray(p.read_bytes())
    data[len(data) // 2] ^= 0xFF
    (tmp_path / "bad.json.gz").write_bytes(bytes(data))
    with pytest.raises(DataError, match="corrupt"):
        read_episodes(tmp_path / "bad.json.gz")
    doc = json.loads(gzip.decompress(p.read_bytes()))
    doc["episodes"][0]["info"]["geodesic_distance"] = 0.5 * doc["episodes"][0]["info"]["euclidean_distance"]
    (tmp_path / "inv.json.gz").write_bytes(gzip.compress(json.dumps(doc).encode()))
    with pytest.raises(DataError, match="geodesic_distance is smaller"):
        read_episodes(tmp_path / "inv.json.gz")


def _edited_episode_file(tmp_path, grid, edit) -> Path:
    """A two-episode file whose JSON document ``edit`` changed in place."""
    p = write_episodes(tmp_path / "e.json.gz", sample_episodes(grid, "s7", 2, EpisodeSamplerConfig(), 0.18, seed=0))
    doc = json.loads(gzip.decompress(p.read_bytes()))
    edit(doc["episodes"])
    (tmp_path / "edited.json.gz").write_bytes(gzip.compress(json.dumps(doc).encode()))
    return tmp_path / "edited.json.gz"


@pytest.mark.parametrize("field", ["episode_id", "scene_id"])
@pytest.mark.parametrize("value", ["../../../x", "a/b", "..", ".hidden", "", "x" * 200])
def test_ids_that_would_escape_or_nest_an_output_folder_are_refused(tmp_path, scene_and_grid, field, value):
    path = _edited_episode_file(tmp_path, scene_and_grid[1], lambda eps: eps[0].update({field: value}))
    with pytest.raises(DataError, match="not a safe name"):
        read_episodes(path)


def test_duplicate_episode_ids_are_refused(tmp_path, scene_and_grid):
    path = _edited_episode_file(tmp_path, scene_and_grid[1], lambda eps: eps[1].update(episode_id=eps[0]["episode_id"]))
    with pytest.raises(DataError, match="more than once"):
        read_episodes(path)


def test_a_generated_split_is_in_habitats_layout_and_each_episode_is_read_once(tmp_path):
    """The top-level ``<split>.json.gz`` holds no episode when ``content/`` holds them (habitat-lab's loader
    reads both), but names its scenes; loading reads each content file once, in that order. A dataset in the
    earlier layout (every episode in the top-level file too, no ``content_scenes``) still loads the same."""
    from test_cli import tiny

    from toolkit.config import load_yaml_model
    from toolkit.episodes.dataset import DatasetConfig, load_split
    from toolkit.generate import generate_dataset

    root = generate_dataset(load_yaml_model(tiny(tmp_path), DatasetConfig), tmp_path / "d")
    split = root / "episodes" / "train"
    top = json.loads(gzip.decompress((split / "train.json.gz").read_bytes()))
    assert top["episodes"] == [] and top["content_scenes"] == ["train_000", "train_001"]
    episodes, scenes = load_split(root, "train")
    per_scene = [e for s in top["content_scenes"] for e in read_episodes(split / "content" / f"{s}.json.gz")]
    assert [e.episode_id for e in episodes] == [e.episode_id for e in per_scene]
    assert len({e.episode_id for e in episodes}) == len(episodes) > 0 and set(scenes) == {"train_000", "train_001"}
    write_episodes(split / "train.json.gz", per_scene)  # the earlier layout
    assert load_split(root, "train")[0] == episodes
    write_episodes(split / "train.json.gz", [], content_scenes=["../../x"])
    with pytest.raises(DataError, match="rename it"):
        load_split(root, "train")
