"""The navigation loop end to end on a tiny generated dataset (rendering + SLAM): marked slow."""

import json

import pytest
from conftest import make_tiny_dataset

from toolkit.config import validate_model
from toolkit.errors import ConfigError
from toolkit.navigate import NavigateConfig, navigate

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    return make_tiny_dataset(tmp_path_factory.mktemp("nav"))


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
            "record": planner == "oracle",
        },
        NavigateConfig,
    )
    summary = navigate(cfg)
    if planner == "oracle":  # the recorded-dataset writer wired into the loop
        folders = list((tmp_path / "episodes").iterdir())
        assert len(folders) == 1 and (folders[0] / "frames.parquet").is_file()
    assert summary["episodes"] == 1
    rows = [json.loads(ln) for ln in (tmp_path / "episodes.jsonl").read_text().splitlines()]
    assert rows[0]["outcome"] in {"success", "collision", "tracking_failure", "timeout"}
    # the outcome agrees with the run: the step limit (40), and only it, makes a timeout
    assert (rows[0]["outcome"] == "timeout") == (rows[0]["steps"] == 40), rows[0]
    assert (rows[0]["outcome"] == "success") == rows[0]["success"]
    assert 0.0 <= rows[0]["spl"] <= 1.0 and (rows[0]["spl"] == 0.0) == (not rows[0]["success"])
    assert rows[0]["steps"] >= 1 and json.loads((tmp_path / "summary.json").read_text()) == summary


def test_oracle_needs_discrete_actions(dataset, tmp_path):
    cfg = validate_model(
        {"dataset": str(dataset), "planner": "oracle", "out_dir": str(tmp_path), "env": {"action_mode": "velocity"}},
        NavigateConfig,
    )
    with pytest.raises(ConfigError, match="discrete"):
        navigate(cfg)


def test_orbslam3_in_the_loop_drives_the_episode_with_its_pose_and_state(dataset, tmp_path):
    """stack.slam.backend: orbslam3 with the shipped vocabulary: the oracle drives an episode on ORB-SLAM3's
    pose and tracking state, the nav map is built from its poses, and the outputs say which SLAM ran."""
    pytest.importorskip("pyorbslam3")
    cfg = validate_model(
        {
            "dataset": str(dataset),
            "planner": "oracle",
            "stack": {"pose": "slam", "slam": {"backend": "orbslam3"}},
            "max_episodes": 1,
            "out_dir": str(tmp_path),
            "env": {"max_episode_steps": 30},
            "record": True,
        },
        NavigateConfig,
    )
    summary = navigate(cfg)
    assert summary["episodes"] == 1
    (folder,) = list((tmp_path / "episodes").iterdir())
    import pandas as pd

    frames = pd.read_parquet(folder / "frames.parquet")
    ok = frames["tracking_state"] == "OK"
    assert ok.sum() >= 10  # ORB-SLAM3 initialised and tracked
    est = frames.loc[ok, ["est_base_x", "est_base_y"]].to_numpy()
    assert abs(est[-1] - est[0]).max() > 0.05  # its poses moved with the robot
    info = json.loads((folder / "episode.json").read_text())
    assert "ORB-SLAM3" in json.dumps(info)


def test_a_run_whose_slam_never_initialised_says_so(dataset, tmp_path):
    """No frame can start a map (more features with depth needed than the extractor keeps): the run is not a
    timeout of a robot that knew where it was, and the failure table must tell the two apart."""
    cfg = validate_model(
        {
            "dataset": str(dataset),
            "planner": "random",
            "stack": {"pose": "slam", "slam": {"tracking": {"init_min_features": 5000}}},
            "max_episodes": 1,
            "out_dir": str(tmp_path),
            "env": {"max_episode_steps": 4},
        },
        NavigateConfig,
    )
    navigate(cfg)
    row = json.loads((tmp_path / "episodes.jsonl").read_text().splitlines()[0])
    assert row["outcome"] == "not_initialized" and row["lost_frames"] == row["steps"] + 1, row
