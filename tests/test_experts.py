"""Trackability maps, the mode experts and the Safe expert on hand-built scenes."""

from __future__ import annotations

import math

import numpy as np
import pytest

from toolkit.errors import DataError
from toolkit.experts.field import CostField, FieldConfig
from toolkit.experts.modes import ModeExperts
from toolkit.robot import Action, RobotConfig
from toolkit.scenes.occupancy import compute_occupancy
from toolkit.scenes.rooms import box_room
from toolkit.scenes.trackability import TrackabilityConfig, TrackabilityMap
from toolkit.sim.kinematics import CollisionWorld, Pose2D
from toolkit.slam.config import ORBConfig

ROBOT = RobotConfig()


def _experts(spec, tmap=None) -> ModeExperts:
    grid = compute_occupancy(spec, ROBOT.height)
    return ModeExperts(grid, CollisionWorld(spec, ROBOT.height), ROBOT, tmap)


def test_collision_avoidance_expert_turns_away_from_a_wall_ahead():
    spec = box_room(4.0, 3.0)
    experts = _experts(spec)
    # facing the east wall (inner face at x = 3.95): the body's front 0.25 m from it
    pose = Pose2D(3.95 - 0.25 - ROBOT.radius, 1.5, 0.0)
    action = experts.collision_avoidance(pose)
    assert action in (Action.TURN_LEFT, Action.TURN_RIGHT)
    # kept up, the turn clears the wall (a 90 deg turn on the 0.24 m turning radius) and opens the view
    after = experts.rollout(pose, action, steps=8)
    assert len(after) == 8 and experts.free_ahead(after[-1]) > experts.free_ahead(pose) + 0.5
    assert len(experts.rollout(pose, Action.FORWARD)) < experts.cfg.horizon  # driving on would collide
    # with a goal to the north-west, it turns left (away from the wall and towards the goal)
    grid = compute_occupancy(spec, ROBOT.height)
    field = CostField(grid, ROBOT.radius, (0.6, 2.5), None, FieldConfig())
    assert experts.collision_avoidance(pose, field) == Action.TURN_LEFT


def _drive(experts: ModeExperts, pose: Pose2D, field: CostField, goal, steps: int = 200) -> tuple[int, int, int]:
    """Steps to within 0.2 m of ``goal`` driving by the normal expert, the steps whose action collided and
    those whose camera saw an obstacle nearer than Th_depth (where collision avoidance would fire)."""
    hits = near = 0
    for k in range(1, steps + 1):
        pose, hit = experts.step(pose, experts.normal(pose, field))
        hits += hit
        near += experts.sees_near(pose, 0.3)
        if math.hypot(pose.x - goal[0], pose.y - goal[1]) < 0.2:
            return k, hits, near
    return steps, hits, near


def test_normal_search_sees_the_turning_radius_and_keeps_off_the_walls():
    """From a corner facing into it, with the goal in the opposite corner: the oracle's steering order
    turns on the spot's arc along the walls; the 3-step search gets there sooner, never collides and
    spends fewer steps with a wall in front of the camera."""
    from toolkit.experts.modes import ExpertConfig

    spec = box_room(4.0, 3.0)
    grid = compute_occupancy(spec, ROBOT.height)
    collision = CollisionWorld(spec, ROBOT.height)
    goal = (3.3, 2.4)
    field = CostField(grid, ROBOT.radius, goal, None, FieldConfig(weight=0))
    start = Pose2D(0.6, 0.6, math.radians(225))
    assert ModeExperts(grid, collision, ROBOT, None).sees_near(Pose2D(3.95 - 0.3, 1.5, 0.0), 0.3)
    assert not ModeExperts(grid, collision, ROBOT, None).sees_near(Pose2D(2.0, 1.5, 0.0), 0.3)
    steer = _drive(ModeExperts(grid, collision, ROBOT, None), start, field, goal)
    search = _drive(ModeExperts(grid, collision, ROBOT, None, ExpertConfig(normal="search")), start, field, goal)
    assert search[1] == 0 and search[0] < steer[0] and search[2] <= steer[2], (steer, search)


@pytest.fixture(scope="module")
def half_plain_room():
    """A room whose east and north walls are plain and whose floor is plain; west and south textured."""
    from toolkit.planning.trackability import build_trackability

    spec = box_room(4.0, 3.0, walls=("brick", "white", "brick", "white"), floor="plain_floor", scene_id="half_plain")
    grid = compute_occupancy(spec, ROBOT.height)
    cfg = TrackabilityConfig(resolution=1.0, headings=8)
    tmap, cost = build_trackability(spec, grid, ROBOT, ORBConfig(), cfg)
    return spec, grid, tmap, cost


def test_trackability_map_sees_plain_and_textured_walls(half_plain_room):
    spec, _, tmap, cost = half_plain_room
    assert cost["views"] == int(tmap.sampled.sum()) * 8
    x, y = 2.0, 1.5
    east, west = tmap.at(x, y, 0.0), tmap.at(x, y, math.pi)
    assert west > 2 * east, (west, east)
    # the interpolation in heading passes through the sampled values
    r, c = np.argwhere(tmap.sampled)[0]
    cx, cy = tmap.cell_center(int(r), int(c))
    assert tmap.at(cx, cy, tmap.heading(3)) == pytest.approx(float(tmap.n_depth[r, c, 3]), abs=1e-3)


def test_tracking_failure_expert_turns_towards_the_textured_wall(half_plain_room):
    spec, _, tmap, _ = half_plain_room
    experts = _experts(spec, tmap)
    # facing the plain east wall; the textured south wall is to the right
    action = experts.tracking_failure_avoidance(Pose2D(2.5, 1.5, math.radians(-20)))
    assert action == Action.TURN_RIGHT
    # facing the plain north wall; the textured west wall is to the left
    assert experts.tracking_failure_avoidance(Pose2D(2.0, 1.5, math.radians(110))) == Action.TURN_LEFT


def test_feature_aware_path_prefers_trackable_views():
    """A synthetic map: every view along +x is untrackable. With weight 0 the field is the shortest path
    (straight east); weighted, the path to an eastern goal avoids facing east."""
    spec = box_room(4.0, 3.0)
    grid = compute_occupancy(spec, ROBOT.height)
    shape = (6, 8, 8)
    counts = np.full(shape, 800, np.uint16)
    counts[:, :, 0] = 0  # heading 0 (+x) sees nothing
    tmap = TrackabilityMap(counts, counts, np.ones(shape[:2], bool), 0.5, grid.origin, "synthetic")
    goal = (3.4, 1.5)
    plain = CostField(grid, ROBOT.radius, goal, None, FieldConfig(weight=0))
    aware = CostField(grid, ROBOT.radius, goal, tmap, FieldConfig(weight=4))
    assert plain.cost(0.6, 1.5) == pytest.approx(2.8, abs=0.1)
    # the weighted path zig-zags diagonally (trackable views) instead of looking straight east
    assert aware.cost(0.6, 1.5) == pytest.approx(2.8 * math.sqrt(2), abs=0.15)
    path = aware.path(0.6, 1.5)
    steps = np.diff(path[1:-1], axis=0)
    assert np.isclose(path[-1], goal).all() and not any(abs(dy) < 1e-6 and dx > 0 for dx, dy in steps)


class _CountView:
    """A fake render: a feature count, and full overlap with any earlier view that is not blind."""

    def __init__(self, n_depth: int):
        self.n_depth = n_depth

    def sees(self, earlier) -> int:
        return min(self.n_depth, earlier.n_depth)


def _rendered_experts(spec, blind_if, tmap=None):
    from toolkit.experts.lattice import ViewCounts
    from toolkit.experts.modes import ExpertConfig

    grid = compute_occupancy(spec, ROBOT.height)
    views = ViewCounts(None, grid, 60, lambda x, y, yaw: _CountView(0 if blind_if(math.degrees(yaw) % 360) else 800))
    cfg = ExpertConfig(views="rendered")
    return grid, ModeExperts(grid, CollisionWorld(spec, ROBOT.height), ROBOT, tmap, cfg, views), views


def test_rendered_views_keep_the_normal_expert_out_of_a_blind_turn():
    """Every view facing north-east to north-west is blind. The path north asks for a left turn into one;
    with rendered views the normal expert takes the other turn, without it (or told not to check) it
    turns left."""
    spec = box_room(4.0, 3.0)
    grid, experts, views = _rendered_experts(spec, lambda deg: 45 < deg < 135)
    field = CostField(grid, ROBOT.radius, (2.0, 2.6), None, FieldConfig(weight=0))
    pose = Pose2D(2.0, 1.0, math.radians(40))
    assert _experts(spec).normal(pose, field) == Action.TURN_LEFT
    assert experts.normal(pose, field, check_views=False) == Action.TURN_LEFT
    assert experts.normal(pose, field) == Action.TURN_RIGHT
    assert views.renders >= 2  # the blind view it refused and the one it took
    with pytest.raises(ValueError, match="rendered view counts"):
        ModeExperts(grid, CollisionWorld(spec, ROBOT.height), ROBOT, None, experts.cfg)


def test_rendered_views_keep_collision_avoidance_from_turning_to_a_blank_wall():
    """Facing the east wall with a goal to the north-west, collision avoidance turns left; when every view
    left of east is blind (and those to the right are not) it turns right instead, and without the check
    (another mode's label) it still turns left."""
    spec = box_room(4.0, 3.0)
    grid = compute_occupancy(spec, ROBOT.height)
    field = CostField(grid, ROBOT.radius, (0.6, 2.5), None, FieldConfig())
    pose = Pose2D(3.95 - 0.25 - ROBOT.radius, 1.5, 0.0)
    _, experts, _ = _rendered_experts(spec, lambda deg: 5 < deg < 180)
    assert experts.collision_avoidance(pose, field, check_views=False) == Action.TURN_LEFT
    assert experts.collision_avoidance(pose, field) == Action.TURN_RIGHT
    _, all_blind, _ = _rendered_experts(spec, lambda deg: True)  # no choice keeps the track: clearance decides
    assert all_blind.collision_avoidance(pose, field) == Action.TURN_LEFT


def test_rendered_views_drive_the_tracking_failure_expert():
    """The trackability map predicts the same count everywhere (so the map-based expert goes by progress
    towards an eastern goal: forward); the renders see features only facing south: it turns right."""
    spec = box_room(4.0, 3.0)
    grid = compute_occupancy(spec, ROBOT.height)
    shape = (6, 8, 8)
    counts = np.full(shape, 500, np.uint16)
    tmap = TrackabilityMap(counts, counts, np.ones(shape[:2], bool), 0.5, grid.origin, "uniform")
    _, experts, _ = _rendered_experts(spec, lambda deg: not 200 < deg < 340, tmap)
    field = CostField(grid, ROBOT.radius, (3.5, 1.5), None, FieldConfig(weight=0))
    pose = Pose2D(1.5, 1.5, 0.0)
    assert experts.tracking_failure_avoidance(pose, field, check_views=False) == Action.FORWARD
    assert experts.tracking_failure_avoidance(pose, field) == Action.TURN_RIGHT


def test_trackability_file_roundtrip_and_stale_key(tmp_path, half_plain_room):
    from toolkit.planning.trackability import load_or_build, map_key

    spec, grid, tmap, _ = half_plain_room
    tmap.save(tmp_path / "trackability.npz")
    back = TrackabilityMap.load(tmp_path / "trackability.npz", expected_key=tmap.key)
    assert np.array_equal(back.n_depth, tmap.n_depth) and back.origin == tmap.origin
    other = ORBConfig(n_features=500)
    cfg = TrackabilityConfig(resolution=1.0, headings=8)
    assert map_key(spec, ROBOT, other, cfg) != tmap.key
    with pytest.raises(DataError, match="stale"):
        TrackabilityMap.load(tmp_path / "trackability.npz", expected_key=map_key(spec, ROBOT, other, cfg))
    (tmp_path / "bad.npz").write_bytes(b"not a zip")
    with pytest.raises(DataError, match="corrupt"):
        TrackabilityMap.load(tmp_path / "bad.npz")
    with pytest.raises(DataError, match="does not exist"):
        TrackabilityMap.load(tmp_path / "missing.npz")
    # the same settings reuse the file; other extractor settings rebuild it
    assert load_or_build(tmp_path, spec, grid, ROBOT, ORBConfig(), cfg)[1] is False
    rebuilt, again = load_or_build(tmp_path, spec, grid, ROBOT, other, cfg)
    assert again is True and rebuilt.key == map_key(spec, ROBOT, other, cfg)
    assert (tmp_path / "trackability.png").is_file()


def test_sampled_starts_are_trackable_and_the_expert_refuses_a_stale_map(tracked_dataset):
    from toolkit.episodes.dataset import load_split
    from toolkit.experts.safe import load_scene_trackability
    from toolkit.planning.trackability import ViewProbe
    from toolkit.scenes.spec import SceneSpec

    out = tracked_dataset
    episodes, scenes = load_split(out, "test")
    spec = SceneSpec.load(scenes[episodes[0].scene_id])
    probe = ViewProbe(spec, ROBOT, ORBConfig())
    try:
        for ep in episodes:
            n_all, n_depth = probe.counts(*ep.start_position[:2], ep.start_yaw)
            assert n_depth >= TrackabilityConfig().min_start_features, (ep.episode_id, n_depth)
            assert probe.slam_tracks_first_turns(*ep.start_position[:2], ep.start_yaw, 3), ep.episode_id
    finally:
        probe.close()
    assert load_scene_trackability(out, spec, ROBOT).headings == 4
    with pytest.raises(DataError, match="stale"):
        load_scene_trackability(out, spec, ROBOT, ORBConfig(n_features=600))


def test_camera_sits_at_the_front_of_the_body():
    T = ROBOT.T_base_camera
    assert T[0, 3] == pytest.approx(0.15) and T[2, 3] == pytest.approx(0.45)
    assert np.allclose(T[:3, 2], [1, 0, 0])  # the optical axis looks along the base's +x
    with pytest.raises(ValueError, match="outside the body"):
        RobotConfig(radius=0.1, camera={"mount_forward": 0.15})


def test_generator_stages_draw_from_their_own_streams():
    """More furniture changes the furniture, never the layout or the wall materials."""
    from toolkit.scenes.generator import FeaturelessLevels, SceneGenConfig, generate_scene

    lv = FeaturelessLevels(0.3, 0.2, 0.2)
    few = generate_scene(SceneGenConfig.model_validate({"furniture": {"density": 0.05}}), 7, "s", lv)
    many = generate_scene(SceneGenConfig.model_validate({"furniture": {"density": 0.3}}), 7, "s", lv)
    walls = [(b.name, b.center, b.half_size, b.material) for b in few.boxes if b.name.startswith("wall")]
    assert walls == [(b.name, b.center, b.half_size, b.material) for b in many.boxes if b.name.startswith("wall")]
    assert few.rooms == many.rooms and few.doors == many.doors
    n_furniture = [sum(b.role.value == "furniture" for b in s.boxes) for s in (few, many)]
    assert n_furniture[0] < n_furniture[1]


def test_wilson_interval():
    from toolkit.metrics.navigation import wilson_interval

    lo, hi = wilson_interval(0, 20)
    assert lo == 0.0 and hi == pytest.approx(0.161, abs=1e-3)
    lo, hi = wilson_interval(80, 100)
    assert lo == pytest.approx(0.711, abs=1e-3) and hi == pytest.approx(0.867, abs=1e-3)
    lo, hi = wilson_interval(20, 20)  # n / n: the mirror of 0 / n
    assert hi == 1.0 and lo == pytest.approx(1 - 0.161, abs=1e-3)
    assert wilson_interval(0, 0) == (0.0, 1.0)  # no runs: nothing is known


def test_expert_drives_and_labels_every_recorded_frame(expert_recording):
    """The Safe expert as a record driver with expert labels (ground-truth pose: fast)."""
    import pandas as pd

    from toolkit.robot import Action

    episodes = sorted((expert_recording / "episodes").iterdir())
    assert len(episodes) == 3
    for ep in episodes:
        f = pd.read_parquet(ep / "frames.parquet")
        assert set(f["expert_mode"]) <= {"normal", "collision_avoidance", "tracking_failure_avoidance"}
        assert f["expert_normal"].isin([Action.FORWARD, Action.TURN_LEFT, Action.TURN_RIGHT, Action.BACKWARD]).all()
        assert f["expert_tracking_failure_avoidance"].between(0, 3).all()
        assert f["trackability_predicted"].notna().all()
        # the normal label steers to the held waypoint (map frame -> world frame): a left-turn label where
        # the waypoint lies to the left, a right-turn label where it lies to the right
        f = f[f["action"] >= 0]
        far = f["waypoint_distance"] > 0.3
        left = f[far & (f["expert_normal"] == Action.TURN_LEFT)]["waypoint_angle"]
        right = f[far & (f["expert_normal"] == Action.TURN_RIGHT)]["waypoint_angle"]
        assert len(left) + len(right) > 0
        assert ((left > 0).sum() + (right < 0).sum()) / (len(left) + len(right)) > 0.9


def test_verify_reports_a_stale_or_missing_trackability_map(tmp_path, tracked_dataset):
    import shutil

    from toolkit.generate import verify_generated

    copy = tmp_path / "copy"
    shutil.copytree(tracked_dataset, copy)
    assert verify_generated(copy) == []
    path = next(copy.glob("scenes/*/trackability.npz"))
    tmap = TrackabilityMap.load(path)
    tmap.key = "0" * 16
    tmap.save(path)
    assert any("stale" in p for p in verify_generated(copy))
    path.unlink()
    assert any("does not exist" in p for p in verify_generated(copy))


def test_commanded_motion_prior_of_the_camera():
    """The SLAM's motion prior: forward moves the camera along its optical axis; a turn on the spot swings
    the camera (0.15 m ahead of the centre) on a circle and rotates it about its (downward) y axis."""
    from toolkit.planning.stack import camera_motion

    T_bc = ROBOT.T_base_camera
    fwd = camera_motion(T_bc, 0.2, 0.0, 0.5)
    assert np.allclose(fwd[:3, 3], [0, 0, 0.1]) and np.allclose(fwd[:3, :3], np.eye(3))
    theta = math.radians(12)
    turn = camera_motion(T_bc, 0.0, theta / 0.5, 0.5)
    assert np.linalg.norm(turn[:3, 3]) == pytest.approx(2 * 0.15 * math.sin(theta / 2), abs=1e-9)
    assert turn[0, 3] < 0  # a left turn moves the camera to its left (optical x points right)
    axis_angle = math.atan2(turn[0, 2], turn[2, 2])  # where the optical axis points, in the camera's x-z plane
    assert axis_angle == pytest.approx(-theta)
