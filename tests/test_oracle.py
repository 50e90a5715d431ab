"""The oracle on the demo dataset's episodes with ground-truth pose (no rendering): if it fails, the
episodes or the collision model are wrong."""

import collections

import pytest

from toolkit.config import load_yaml_model
from toolkit.episodes.dataset import DatasetConfig, load_split
from toolkit.generate import generate_dataset
from toolkit.planning.oracle import Oracle
from toolkit.scenes.spec import SceneSpec
from toolkit.sim.env import make_env

pytestmark = pytest.mark.slow


def test_oracle_succeeds_on_at_least_95_percent_of_demo_episodes(tmp_path):
    data = generate_dataset(load_yaml_model("datasets/demo.yaml", DatasetConfig), tmp_path / "demo")
    outcomes = collections.Counter()
    for split in ("train", "test"):
        episodes, scenes = load_split(data, split)
        by_scene = collections.defaultdict(list)
        for e in episodes:
            by_scene[e.scene_id].append(e)
        for scene_id, eps in by_scene.items():
            env = make_env(SceneSpec.load(scenes[scene_id]), eps, obs_mode="none")
            base = env.unwrapped
            for i, e in enumerate(eps):
                env.reset(options={"episode_index": i})
                oracle = Oracle(base.gt_map, base.cfg.robot, e.goal.position[:2], base.collision_world)
                for _ in range(500):
                    _, _, terminated, truncated, info = env.step(
                        int(oracle.act(base.pose.x, base.pose.y, base.pose.yaw))
                    )
                    if terminated or truncated:
                        break
                outcomes["success" if info["success"] else "collision" if info["collision"] else "timeout"] += 1
            env.close()
    total = sum(outcomes.values())
    assert total == 16
    assert outcomes["collision"] == 0
    assert outcomes["success"] >= 0.95 * total, outcomes
