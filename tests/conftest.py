"""Shared fixtures: small hand-built scenes whose geometry the tests know exactly."""

from __future__ import annotations

import math

import pytest

from toolkit.episodes.episode import EpisodeInfo, Goal, PointNavEpisode
from toolkit.geometry import yaw_to_quat_xyzw
from toolkit.scenes.rooms import box_room
from toolkit.scenes.spec import SceneSpec


def episode_at(
    x: float, y: float, yaw: float, goal: tuple[float, float], scene_id: str = "box_room"
) -> PointNavEpisode:
    d = math.hypot(goal[0] - x, goal[1] - y)
    return PointNavEpisode(
        episode_id="0",
        scene_id=scene_id,
        start_position=(x, y, 0.0),
        start_rotation=tuple(yaw_to_quat_xyzw(yaw)),
        goals=[Goal(position=(*goal, 0.0))],
        info=EpisodeInfo(geodesic_distance=d, euclidean_distance=d),
    )


@pytest.fixture
def room() -> SceneSpec:
    return box_room()
