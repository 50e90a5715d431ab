"""The Safe expert's view-aware planner (Hybrid A* over x, y, heading) on hand-built scenes."""

from __future__ import annotations

import math

import numpy as np
import pytest

from toolkit.experts.lattice import LatticeConfig, LatticePlanner, ViewCounts
from toolkit.robot import Action, RobotConfig
from toolkit.scenes.occupancy import compute_occupancy
from toolkit.scenes.rooms import box_room
from toolkit.scenes.trackability import TrackabilityMap
from toolkit.sim.kinematics import CollisionWorld, Pose2D

ROBOT = RobotConfig()


def _room():
    spec = box_room(5.0, 3.0)
    return spec, compute_occupancy(spec, ROBOT.height)


def _synthetic_map(grid, blind_headings=()) -> TrackabilityMap:
    """800 features everywhere, 0 at the given heading indices (of 12, every 30 deg)."""
    shape = (6, 10, 12)
    counts = np.full(shape, 800, np.uint16)
    for k in blind_headings:
        counts[:, :, k] = 0
    return TrackabilityMap(counts, counts, np.ones(shape[:2], bool), 0.5, grid.origin, "synthetic")


def _east_blind(yaw: float) -> bool:
    return abs(math.remainder(yaw, 2 * math.pi)) < math.radians(75)


def _replay(spec, start: Pose2D, actions) -> Pose2D:
    """Execute a plan with the simulator's exact kinematics; no step may collide."""
    world, pose = CollisionWorld(spec, ROBOT.height), start
    for a in actions:
        v, w = ROBOT.velocities(a)
        pose, hit, _ = world.move(pose, v, w, ROBOT.action_duration, ROBOT.radius)
        assert not hit
    return pose


def test_plan_reaches_the_goal_forwards_when_every_view_is_trackable():
    spec, grid = _room()
    views = ViewCounts(_synthetic_map(grid), grid, 60)
    goal = (4.2, 1.5)
    planner = LatticePlanner(grid, ROBOT, goal, 0.2, views)
    start = Pose2D(0.8, 1.5, 0.0)
    plan = planner.search(start)
    assert plan.complete and plan.actions
    end = _replay(spec, start, plan.actions)
    assert math.hypot(end.x - goal[0], end.y - goal[1]) <= 0.2
    assert end == plan.poses[-1]  # the planner's motion model is the simulator's
    # 3.4 m straight ahead at 0.1 m a step, with nothing to avoid: no detours, no reversing
    assert len(plan.actions) <= 36 and Action.BACKWARD not in plan.actions


def test_plan_drives_backwards_when_the_way_ahead_is_blind():
    """Every view within 75 deg of east is blind and the goal is east: turning round would pass through
    a run of blind views, so the plan reverses towards the goal facing west (the paper's backward action)."""
    spec, grid = _room()
    views = ViewCounts(_synthetic_map(grid, blind_headings=(0, 1, 2, 10, 11)), grid, 60)
    goal = (4.0, 1.5)
    planner = LatticePlanner(grid, ROBOT, goal, 0.2, views, LatticeConfig(max_blind_run=1))
    start = Pose2D(1.0, 1.5, math.pi)
    plan = planner.search(start)
    assert plan.complete
    assert plan.actions.count(Action.BACKWARD) >= 25
    runs, run = [], 0
    for c in plan.counts:
        run = run + 1 if c < planner.cfg.bad else 0
        runs.append(run)
    assert max(runs) <= 1
    end = _replay(spec, start, plan.actions)
    assert math.hypot(end.x - goal[0], end.y - goal[1]) <= 0.2


def test_rendered_views_correct_a_wrong_prediction():
    """The map predicts every view trackable but the 'rendered' views towards the east are blind: the
    plan that the renders contradict is searched again, and the kept plan's first views are trackable."""
    spec, grid = _room()
    rendered = []

    def render(x: float, y: float, yaw: float) -> int:
        rendered.append((x, y, yaw))
        return 0 if _east_blind(yaw) else 800

    views = ViewCounts(_synthetic_map(grid), grid, 60, render)
    cfg = LatticeConfig(verify_steps=20, max_blind_run=1)
    planner = LatticePlanner(grid, ROBOT, (4.0, 1.5), 0.2, views, cfg)
    start = Pose2D(1.0, 1.5, math.pi / 2)  # facing north
    naive = planner.search(start)
    assert naive.actions[0] == Action.TURN_RIGHT  # believing the map, it turns to face the goal
    plan = planner.plan(start)
    assert rendered and views.renders == len(views.rendered)
    first = [render(p.x, p.y, p.yaw) for p in plan.poses[: cfg.verify_steps]]
    assert all(c > 0 for c in first)
    assert plan.actions[0] == Action.TURN_LEFT and Action.BACKWARD in plan.actions  # faces west, reverses
    # a rendered view is rendered once per (cell, heading bin)
    n = views.renders
    views.render(plan.poses[0].x, plan.poses[0].y, plan.poses[0].yaw)
    assert views.renders == n


def test_plan_keeps_the_clearance_margin():
    spec, grid = _room()
    views = ViewCounts(_synthetic_map(grid), grid, 60)
    planner = LatticePlanner(grid, ROBOT, (4.4, 2.6), 0.2, views, LatticeConfig(margin=0.05))
    plan = planner.search(Pose2D(0.6, 0.5, 0.0))
    assert plan.complete
    clear = CollisionWorld(spec, ROBOT.height).clearance(np.array([[p.x, p.y] for p in plan.poses]))
    # the grid's clearance is sampled at cell centres (0.05 m): within half a cell diagonal of the margin
    assert clear.min() > ROBOT.radius + 0.05 - 0.036


def test_unreachable_goal_gives_an_incomplete_plan_within_the_budget():
    spec, grid = _room()
    views = ViewCounts(_synthetic_map(grid), grid, 60)
    planner = LatticePlanner(grid, ROBOT, (9.0, 9.0), 0.2, views, LatticeConfig(max_expansions=500))
    plan = planner.search(Pose2D(1.0, 1.5, 0.0))
    assert not plan.complete and plan.actions == []


@pytest.mark.slow
def test_borrowed_view_probe_puts_the_robot_back():
    from toolkit.planning.trackability import ViewProbe
    from toolkit.sim.env import EnvConfig, make_env
    from toolkit.slam.config import ORBConfig

    spec = box_room(4.0, 3.0, walls=("brick", "white", "brick", "white"), scene_id="probe")
    env = make_env(spec, [], config=EnvConfig(robot=ROBOT))
    env.reset(seed=0)
    try:
        base = env.unwrapped
        base.pose = Pose2D(2.0, 1.5, 0.3)
        base._place_robot()
        before = base._render_rgbd()["rgb"][0].numpy().copy()
        probe = ViewProbe(None, ROBOT, ORBConfig(), env=env)
        west, east = probe.counts(2.0, 1.5, math.pi)[1], probe.counts(2.0, 1.5, 0.0)[1]
        assert west > 2 * east  # west wall brick, east wall white
        assert base.pose == Pose2D(2.0, 1.5, 0.3)
        assert np.array_equal(base._render_rgbd()["rgb"][0].numpy(), before)
        probe.close()  # borrowed: the env stays open
        assert base._render_rgbd()["rgb"].shape[0] == 1
    finally:
        env.close()


class _FakeView:
    """A render whose overlap with another is chosen by the test: west of x = 1.6 m a right turn keeps
    nothing in view."""

    def __init__(self, x: float, yaw: float):
        self.n_depth, self.x, self.yaw = 800, x, yaw

    def sees(self, earlier) -> int:
        turned = math.remainder(self.yaw - earlier.yaw, 2 * math.pi)
        return 0 if turned < -math.radians(6) and earlier.x < 1.6 else 800


def test_a_step_that_swaps_the_whole_view_is_blocked():
    """Every view is trackable but near the start a right turn keeps none of the last view's features (a
    door jamb sweeping across the camera): the verified plan makes no right turn there."""
    spec, grid = _room()
    views = ViewCounts(_synthetic_map(grid), grid, 60, lambda x, y, yaw: _FakeView(x, yaw))
    cfg = LatticeConfig(verify_steps=30)
    planner = LatticePlanner(grid, ROBOT, (4.0, 1.5), 0.2, views, cfg)
    start = Pose2D(1.0, 1.5, math.pi / 2)  # facing north, the goal east
    assert planner.search(start).actions[0] == Action.TURN_RIGHT
    plan = planner.plan(start)
    assert views.bad_edges and plan.complete
    before = [start, *plan.poses]
    turns_west = [b.x for a, b in zip(plan.actions, before, strict=False) if a == Action.TURN_RIGHT and b.x < 1.6]
    assert not turns_west
    assert not planner.contradicted(plan, cfg.verify_steps)


def test_carried_features_of_two_rendered_views():
    """A wall of points 2 m ahead: the same view sees all of them, a view turned 90 deg none, and a
    view whose depth shows a nearer occluder none."""
    from toolkit.planning.trackability import RenderedView
    from toolkit.slam.camera import PinholeCamera

    camera = PinholeCamera.from_config(ROBOT.camera)
    T = ROBOT.T_base_camera
    ys, zs = np.meshgrid(np.linspace(-0.8, 0.8, 20), np.linspace(0.1, 0.8, 10))
    wall = np.stack([np.full(ys.size, 2.0 + T[0, 3]), ys.ravel(), zs.ravel()], 1).astype(np.float32)
    depth = np.full((480 // 4, 640 // 4), 2.0, np.float16)
    here = RenderedView(len(wall), wall, T, depth, camera)
    assert here.sees(here) == len(wall)
    from toolkit.geometry import se2_to_matrix

    turned = RenderedView(len(wall), wall, se2_to_matrix(0, 0, math.pi / 2) @ T, depth, camera)
    assert turned.sees(here) == 0
    blocked = RenderedView(len(wall), wall, T, np.full_like(depth, 0.5), camera)
    assert blocked.sees(here) == 0


def test_successors_are_the_simulator_arcs_to_the_last_bit():
    """The scalar successor must give exactly the poses of integrate_arc (the simulator's motion model), and
    refuse exactly the steps whose sub-poses come too close to a wall: a plan is replayed action by action."""
    from toolkit.sim.kinematics import integrate_arc

    spec, grid = _room()
    planner = LatticePlanner(grid, ROBOT, (4.2, 1.5), 0.2, ViewCounts(_synthetic_map(grid), grid, 60))
    rng = np.random.default_rng(3)
    blocked = 0
    for x, y, yaw in zip(rng.uniform(0, 5, 400), rng.uniform(0, 3, 400), rng.uniform(-4, 4, 400), strict=True):
        pose = Pose2D(float(x), float(y), float(yaw))
        for a in Action:
            v, w = ROBOT.velocities(a)
            pts = integrate_arc(pose, v, w, ROBOT.action_duration, 2)
            cells = [grid.world_to_cell(px, py) for px, py, _ in pts]
            clear = all(grid.in_bounds(r, c) and grid.clearance[r, c] > planner.min_clear for r, c in cells)
            got = planner.successor(pose, a)
            blocked += got is None
            if not clear:
                assert got is None
                continue
            ex, ey, eyaw = pts[-1]
            assert got == Pose2D(float(ex), float(ey), float((eyaw + math.pi) % (2 * math.pi) - math.pi))
    assert 0 < blocked < 1600  # both kinds were checked
