"""Rendering and the ManiSkill env (SAPIEN on the CPU through lavapipe): marked slow."""

import math

import gymnasium as gym
import numpy as np
import pytest
from conftest import episode_at

from toolkit.errors import RenderingUnavailableError
from toolkit.robot import Action
from toolkit.scenes.rooms import box_room
from toolkit.sim import vulkan
from toolkit.sim.env import ENV_ID, EnvConfig, make_env

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def env():
    spec = box_room(4.0, 3.0)
    eps = [
        episode_at(2.0, 1.5, 0.0, (3.0, 1.5)),
        episode_at(1.0, 1.0, math.pi / 2, (1.0, 2.2)),
        episode_at(2.0, 1.5, 0.0, (1.0, 1.5)),
        episode_at(3.75, 1.5, 0.0, (1.0, 1.5)),  # camera 5 cm from the wall face x = 3.95
    ]
    e = make_env(spec, eps)
    yield e
    e.close()


def test_observation_spaces_and_dtypes(env):
    obs, info = env.reset(options={"episode_index": 0})
    assert obs["rgb"].shape == (480, 640, 3) and obs["rgb"].dtype == np.uint8
    assert obs["depth"].shape == (480, 640) and obs["depth"].dtype == np.float32
    assert obs["pointgoal"] == pytest.approx([1.0, 0.0], abs=1e-5)
    assert info["T_world_camera"].shape == (4, 4) and info["T_world_camera"][2, 3] == pytest.approx(0.45)
    assert env.observation_space["rgb"].shape == (480, 640, 3)
    # bounded spaces that hold what the env returns (ManiSkill's derived ones are (-inf, inf))
    space = env.observation_space
    assert space.contains(obs), {k: (obs[k].dtype, obs[k].shape) for k in obs}
    assert np.isfinite(space["depth"].high).all() and space["depth"].high.max() == pytest.approx(10.0)
    assert space["rgb"].high.max() == 255 and space["pointgoal"].high[1] == pytest.approx(math.pi)
    assert np.isfinite(space["pointgoal"].high).all()


def test_rgb_is_textured_and_depth_hits_the_known_wall(env):
    obs, _ = env.reset(options={"episode_index": 0})
    assert obs["rgb"].std() > 10  # not a constant image
    # the robot at x = 2.0 looks along +x at the wall face x = 3.95 with its camera 0.15 m ahead of the
    # centre (the front of the body): the centre ray is 1.80 m long
    h, w = obs["depth"].shape
    assert obs["depth"][h // 2, w // 2] == pytest.approx(1.80, abs=0.01)
    # floor pixels at the bottom row: plausible, valid depth within [near, far]
    valid = obs["depth"][obs["depth"] > 0]
    assert valid.min() >= 0.1 and valid.max() <= 10.0


def test_a_wall_nearer_than_the_depth_range_is_seen_and_reads_the_minimum_range(env):
    """The body's front is 2 cm from the wall, the camera 5 cm: the wall fills the view (it is not clipped
    away to show what lies behind it) and every depth pixel reads the sensor's 0.1 m minimum."""
    obs, info = env.reset(options={"episode_index": 3})
    assert not info["collision"]
    assert obs["depth"].min() == pytest.approx(0.1) and obs["depth"].max() == pytest.approx(0.1)
    from toolkit.rl.rewards import depth_stats

    assert depth_stats(obs["depth"], 10.0)[0] == pytest.approx(0.1)  # d_min: collision avoidance's trigger


def test_camera_frame_convention(env):
    _, info = env.reset(options={"episode_index": 1})  # at (1, 1), facing +y
    T = info["T_world_camera"]
    assert T[:3, 2] == pytest.approx([0.0, 1.0, 0.0], abs=1e-6)  # optical z = forward
    assert T[:3, 1] == pytest.approx([0.0, 0.0, -1.0], abs=1e-6)  # optical y = down
    assert T[:3, 3] == pytest.approx([1.0, 1.15, 0.45], abs=1e-6)  # 0.15 m ahead of the base, 0.45 m up


def test_forward_action_moves_ten_centimetres_in_the_env(env):
    env.reset(options={"episode_index": 0})
    _, _, _, _, info = env.step(int(Action.FORWARD))
    assert info["T_world_base"][0, 3] == pytest.approx(2.1, abs=1e-6)
    assert info["path_length"] == pytest.approx(0.1, abs=1e-6)


def test_driving_into_a_wall_ends_in_collision(env):
    env.reset(options={"episode_index": 2})  # goal behind the robot, wall ahead
    for _ in range(40):
        _, reward, terminated, truncated, info = env.step(int(Action.FORWARD))
        if terminated:
            break
    assert terminated and info["collision"] and not info["success"]
    assert info["T_world_base"][0, 3] <= 3.95 - 0.18 + 1e-9


def test_reaching_the_goal_is_success(env):
    env.reset(options={"episode_index": 0})  # goal 1 m straight ahead
    for _ in range(12):
        _, _, terminated, _, info = env.step(int(Action.FORWARD))
        if terminated:
            break
    assert info["success"] and info["distance_to_goal"] <= 0.2 + 1e-6


def test_gymnasium_make_and_velocity_mode():
    spec = box_room(4.0, 3.0)
    raw = gym.make(
        ENV_ID,
        scene=spec,
        episodes=[episode_at(2.0, 1.5, 0.0, (3.0, 1.5))],
        obs_mode="none",
        config=EnvConfig(action_mode="velocity"),
    )
    first, _ = raw.reset(seed=0)
    # gymnasium.make gives the batched torch interface (num_envs = 1); make_env unbatches it to numpy
    assert tuple(first["pointgoal"].shape) == (1, 2) and raw.observation_space["pointgoal"].shape == (1, 2)
    assert raw.observation_space.contains({"pointgoal": first["pointgoal"].numpy()})
    _, _, _, _, info = raw.step(np.array([0.2, 0.0], np.float32))
    assert float(info["T_world_base"][0, 0, 3]) == pytest.approx(2.1, abs=1e-6)
    raw.close()


def test_missing_vulkan_device_gives_install_instructions(monkeypatch):
    import sapien

    def broken():
        raise RuntimeError("failed to find a rendering device")

    vulkan.ensure_rendering_device.cache_clear()
    monkeypatch.setattr(sapien.render, "SapienRenderer", broken)
    with pytest.raises(RenderingUnavailableError) as e:
        vulkan.ensure_rendering_device()
    assert "bookworm-backports" in str(e.value) and "vulkaninfo" in str(e.value)
    vulkan.ensure_rendering_device.cache_clear()
