"""Shared fixtures: small hand-built scenes whose geometry the tests know exactly."""

from __future__ import annotations

import math

import pytest

from toolkit.episodes.episode import EpisodeInfo, Goal, PointNavEpisode
from toolkit.geometry import yaw_to_quat_xyzw
from toolkit.scenes.spec import Box, Light, Material, Role, Room, SceneSpec


def box_room(width: float = 4.0, depth: float = 3.0, t: float = 0.1, height: float = 2.5) -> SceneSpec:
    """One textured rectangular room [0, width] x [0, depth] (wall centre lines), no furniture."""
    walls = [
        ((width / 2, 0.0), (width / 2 + t / 2, t / 2)),
        ((width / 2, depth), (width / 2 + t / 2, t / 2)),
        ((0.0, depth / 2), (t / 2, depth / 2 + t / 2)),
        ((width, depth / 2), (t / 2, depth / 2 + t / 2)),
    ]
    boxes = [
        Box(
            name=f"wall{k}", role=Role.WALL, material="brick", center=(x, y, height / 2), half_size=(hx, hy, height / 2)
        )
        for k, ((x, y), (hx, hy)) in enumerate(walls)
    ]
    boxes.append(
        Box(
            name="floor",
            role=Role.FLOOR,
            material="tiles",
            center=(width / 2, depth / 2, -0.025),
            half_size=(width / 2, depth / 2, 0.025),
        )
    )
    boxes.append(
        Box(
            name="ceiling",
            role=Role.CEILING,
            material="white",
            center=(width / 2, depth / 2, height + 0.025),
            half_size=(width / 2, depth / 2, 0.025),
        )
    )
    return SceneSpec(
        scene_id="box_room",
        seed=0,
        bounds=(0.0, 0.0, width, depth),
        wall_height=height,
        rooms=[Room(name="room0", kind="room", bounds=(0.0, 0.0, width, depth))],
        materials=[
            Material(name="brick", texture="photo/brick", tile_m=1.0),
            Material(name="tiles", texture="photo/floor_tiles", tile_m=0.8),
            Material(name="white", texture=None),
        ],
        boxes=boxes,
        lights=[Light(position=(width / 2, depth / 2, height - 0.3), color=(4.0, 4.0, 4.0))],
    )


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
