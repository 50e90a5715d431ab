"""The view-aware planner on the robot's own knowledge: its texture map and its plans on hand-built nav maps."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from toolkit.experts.texture_map import TextureMap
from toolkit.experts.viewplan import ViewPlanner, ViewPlannerConfig
from toolkit.geometry import se2_to_matrix
from toolkit.planning.astar import FREE, OCCUPIED, UNKNOWN
from toolkit.planning.local import LocalPlannerInput, NavMapView
from toolkit.planning.path import Waypoint
from toolkit.robot import Action, RobotConfig
from toolkit.sim.kinematics import Pose2D, integrate_arc
from toolkit.slam.camera import PinholeCamera

ROBOT = RobotConfig()
RES = 0.05


def _room(width: float = 4.0, depth: float = 2.4) -> NavMapView:
    """A walled room, all of it mapped: x in [0, width], y in [0, depth] (plus a 0.5 m unknown border)."""
    pad = int(0.5 / RES)
    rows, cols = int(depth / RES) + 2 * pad, int(width / RES) + 2 * pad
    grid = np.full((rows, cols), UNKNOWN, np.int8)
    grid[pad : rows - pad, pad : cols - pad] = OCCUPIED
    grid[pad + 1 : rows - pad - 1, pad + 1 : cols - pad - 1] = FREE
    return NavMapView(grid, (-pad * RES, -pad * RES), RES)


def _wall_points(x: float, y0: float, y1: float, n: int = 400) -> np.ndarray:
    """Keypoints with depth spread over the face of the wall at ``x`` between ``y0`` and ``y1``."""
    rng = np.random.default_rng(0)
    return np.stack([np.full(n, x), rng.uniform(y0, y1, n), rng.uniform(0.1, 1.0, n)], axis=1)


def _texture(nav: NavMapView, points: np.ndarray) -> TextureMap:
    tex = TextureMap(PinholeCamera.from_config(ROBOT.camera), math.radians(ROBOT.camera.hfov_deg), 10.0)
    blank = np.zeros((ROBOT.camera.height, ROBOT.camera.width), np.float32)  # no depth: only keypoints mark cells
    tex.update(nav, blank, np.eye(4), points)
    return tex


def test_a_view_counts_the_keypoints_seen_on_the_surfaces_it_faces():
    nav = _room()
    tex = _texture(nav, _wall_points(3.97, 0.7, 1.7))  # a 1 m textured patch on the east wall
    facing = tex.predict(nav, (1.9, 1.2), 0.0)
    assert 0.7 * 400 <= facing <= 400  # the whole patch is in view; the rays sample most of its cells
    assert tex.predict(nav, (1.9, 1.2), math.pi) == 0.0  # the west wall: nothing seen there
    assert tex.predict(nav, (1.9, 1.2), math.pi / 2) < 0.1 * facing  # north: the patch is out of view


def test_rays_into_unknown_space_count_as_configured():
    nav = _room()
    nav.grid[nav.grid != OCCUPIED] = UNKNOWN
    tex = _texture(nav, np.zeros((0, 3)))
    assert tex.predict(nav, (1.9, 1.2), 0.0, rays=32, unknown_points=0.0) == 0.0
    assert tex.predict(nav, (1.9, 1.2), 0.0, rays=32, unknown_points=5.0) == pytest.approx(32 * 5.0)


def _input(nav: NavMapView, pose, goal, points: np.ndarray) -> LocalPlannerInput:
    T_map_camera = se2_to_matrix(*pose) @ ROBOT.T_base_camera
    obs = {"depth": np.zeros((ROBOT.camera.height, ROBOT.camera.width), np.float32)}
    wp = Waypoint(np.asarray(goal, float), 1.0, math.pi, True)
    return LocalPlannerInput(obs, pose, wp, nav, None, (0.0, 0.0), goal, points, T_map_camera)


def _planner(**cfg) -> ViewPlanner:
    env = SimpleNamespace(unwrapped=SimpleNamespace(episode=SimpleNamespace(goal=SimpleNamespace(radius=0.2))))
    return ViewPlanner(env, ROBOT, ViewPlannerConfig(**cfg))


def test_it_reverses_towards_a_goal_behind_it_while_it_faces_the_only_texture():
    """Only the east wall has texture, the goal is 1.6 m west: turning round would face plain walls for many
    frames (the track is lost on the third), so the plan backs up facing the texture, as the Safe expert does."""
    nav = _room()
    marks = _wall_points(3.97, 0.2, 2.2, 1000)
    planner = _planner()
    action = planner.act(_input(nav, (2.4, 1.2, 0.0), (0.8, 1.2), marks))
    assert action == Action.BACKWARD
    rest = [a for a, _ in planner._plan]
    assert rest.count(Action.BACKWARD) >= 10
    assert all(c >= planner.cfg.lattice.bad for _, c in planner._plan[:10])


def test_it_turns_round_when_the_way_behind_is_textured_too():
    """The same room with every wall textured: nothing is blind, so the cheapest plan in time wins — and a
    view that keeps texture never costs more: no plan may contain a blind view."""
    nav = _room()
    walls = [_wall_points(3.97, 0.2, 2.2, 300), _wall_points(0.02, 0.2, 2.2, 300)]
    walls += [np.stack([np.linspace(0.1, 3.9, 300), np.full(300, y), np.full(300, 0.5)], 1) for y in (0.02, 2.38)]
    planner = _planner()
    planner.act(_input(nav, (2.4, 1.2, 0.0), (0.8, 1.2), np.concatenate(walls)))
    assert all(c >= planner.cfg.lattice.bad for _, c in planner._plan)


def test_a_view_that_turns_out_blind_makes_it_plan_again():
    nav = _room()
    marks = _wall_points(3.97, 0.2, 2.2, 1000)
    planner = _planner(replan_every=50)
    planner.act(_input(nav, (2.4, 1.2, 0.0), (0.8, 1.2), marks))
    assert planner._stats["plans"] == 1
    planner.act(_input(nav, (2.3, 1.2, 0.0), (0.8, 1.2), marks))  # as predicted: the plan is followed
    assert planner._stats["plans"] == 1
    planner.act(_input(nav, (2.2, 1.2, 0.0), (0.8, 1.2), np.zeros((0, 3))))  # the view went blind
    assert planner._stats["plans"] == 2 and planner._stats["contradicted"] == 1


def test_obstacles_in_this_frames_depth_are_on_the_planning_map_before_the_nav_map_has_them():
    """Nav-SLAM maps at keyframes only; a wall 1 m ahead in this frame's depth must block the plan now."""
    nav = _room()
    tex = TextureMap(PinholeCamera.from_config(ROBOT.camera), math.radians(ROBOT.camera.hfov_deg), 10.0)
    wall = np.full((ROBOT.camera.height, ROBOT.camera.width), 1.0, np.float32)  # a plane 1 m before the camera
    T_map_camera = se2_to_matrix(1.0, 1.2, 0.0) @ ROBOT.T_base_camera
    tex.update(nav, wall, T_map_camera, np.zeros((0, 3)))
    merged = tex.merged(nav)

    def cell(x, y):
        return int((y - nav.origin[1]) / RES), int((x - nav.origin[0]) / RES)

    x_wall = 1.0 + ROBOT.camera.mount_forward + 1.0
    assert merged.grid[cell(x_wall, 1.2)] == OCCUPIED and nav.grid[cell(x_wall, 1.2)] == FREE
    assert merged.grid[cell(x_wall - 0.3, 1.2)] == FREE
    assert merged.grid[cell(x_wall, 1.2 + 0.8)] == FREE  # beyond the view's edge (57 deg at 1 m: +-0.54 m)


def test_an_evaluation_method_names_it_and_committed_parts_of_other_methods_stay_valid():
    from toolkit.evaluation.config import MethodConfig
    from toolkit.evaluation.run import part_key

    method = MethodConfig.model_validate({"name": "View", "planner": "view", "view": {"unknown_points": 2.0}})
    assert method.view.unknown_points == 2.0 and method.view.lattice.margin == 0.08
    dwa = MethodConfig.model_validate({"name": "DWA", "planner": "dwa"}).model_dump(mode="json")
    before = {k: v for k, v in dwa.items() if k != "view"}  # a method as dumped before `view` existed
    assert part_key({}, dwa, None) == part_key({}, before, None)
    with pytest.raises(ValueError, match="unknown_points"):
        MethodConfig.model_validate({"name": "V", "planner": "view", "view": {"unknown_points": -1}})


def test_a_clearance_cost_keeps_the_plan_off_the_walls():
    """Along a wall to a goal ahead: with the clearance cost the plan's first 2 m keep farther from it."""
    nav = _room()
    marks = np.concatenate([_wall_points(3.97, 0.2, 2.2, 600), _wall_points(0.02, 0.2, 2.2, 600)])

    def farthest_from_the_south_wall(cost: float) -> float:
        planner = _planner(clearance_cost=cost)
        first = planner.act(_input(nav, (0.6, 0.35, 0.0), (3.4, 0.35), marks))  # 0.35 m from the south wall
        pose, ys = Pose2D(0.6, 0.35, 0.0), []
        for a in [first] + [a for a, _ in planner._plan[:19]]:
            x, y, yaw = integrate_arc(pose, *ROBOT.velocities(a), ROBOT.action_duration, 1)[-1]
            pose = Pose2D(float(x), float(y), float(yaw))
            ys.append(pose.y)
        return max(ys)

    assert farthest_from_the_south_wall(3.0) > farthest_from_the_south_wall(0.0) + 0.05
