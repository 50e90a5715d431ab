"""The navigation loop end to end on a tiny generated dataset (rendering + SLAM): marked slow."""

import json

import pytest

from toolkit.config import load_yaml_model, validate_model
from toolkit.episodes.dataset import DatasetConfig, generate_dataset
from toolkit.errors import ConfigError
from toolkit.planning.navigate import NavigateConfig, navigate

pytestmark = pytest.mark.slow

TINY = """name: tiny
seed: 4
output_dir: {out}
scenes:
  apartment: {{size_x: [6, 7], size_y: [5, 6], rooms: [3, 3]}}
featureless: {{walls: 0.0, floor: 0.0, furniture: 0.0}}
episodes: {{min_geodesic: 1.0, max_geodesic: 4.0}}
splits:
  test: {{scenes: 1, episodes_per_scene: 2}}
"""


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    root = tmp_path_factory.mktemp("nav")
    (root / "tiny.yaml").write_text(TINY.format(out=root / "data"))
    return generate_dataset(load_yaml_model(root / "tiny.yaml", DatasetConfig))


@pytest.mark.parametrize("planner,mode", [("oracle", "discrete"), ("dwa", "velocity")])
def test_navigate_runs_episodes_and_writes_outcomes(dataset, tmp_path, planner, mode):
    cfg = validate_model(
        {
            "dataset": str(dataset),
            "planner": planner,
            "stack": {"pose": "slam"},
            "max_episodes": 1,
            "out_dir": str(tmp_path),
            "env": {"action_mode": mode, "max_episode_steps": 40},
        },
        NavigateConfig,
    )
    summary = navigate(cfg)
    assert summary["episodes"] == 1
    rows = [json.loads(ln) for ln in (tmp_path / "episodes.jsonl").read_text().splitlines()]
    assert rows[0]["outcome"] in {"success", "collision", "tracking_failure", "timeout"}
    assert 0.0 <= rows[0]["spl"] <= 1.0 and (rows[0]["spl"] == 0.0) == (not rows[0]["success"])
    assert rows[0]["steps"] >= 1 and json.loads((tmp_path / "summary.json").read_text()) == summary


def test_oracle_needs_discrete_actions(dataset, tmp_path):
    cfg = validate_model(
        {"dataset": str(dataset), "planner": "oracle", "out_dir": str(tmp_path), "env": {"action_mode": "velocity"}},
        NavigateConfig,
    )
    with pytest.raises(ConfigError, match="discrete"):
        navigate(cfg)
