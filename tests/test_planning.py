import math

import numpy as np
import pytest
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from toolkit.episodes.grid_search import STEPS, follow, search
from toolkit.geometry import wrap_angle
from toolkit.planning.astar import astar, costs_from_map, plan_on_map
from toolkit.planning.dwa import DWA, rollout
from toolkit.planning.local import LocalPlanner, LocalPlannerInput, NavMapView
from toolkit.planning.path import local_waypoint, point_along
from toolkit.robot import Action, RobotConfig


def scipy_graph(cost: np.ndarray, factors: np.ndarray | None = None) -> csr_matrix:
    """The metric of grid_search, built independently: entering a cell by step k costs cost x step length
    (x factors[k] of that cell), no corner cutting."""
    rows, cols = cost.shape
    src, dst, w = [], [], []
    for r in range(rows):
        for c in range(cols):
            if not np.isfinite(cost[r, c]):
                continue
            for k, (dr, dc) in enumerate(STEPS):
                nr, nc = r + dr, c + dc
                if 0 <= nr < rows and 0 <= nc < cols and np.isfinite(cost[nr, nc]):
                    if dr and dc and not (np.isfinite(cost[r, nc]) and np.isfinite(cost[nr, c])):
                        continue
                    src.append(r * cols + c)
                    dst.append(nr * cols + nc)
                    f = 1.0 if factors is None else factors[k, nr, nc]
                    w.append((math.sqrt(2) if dr and dc else 1.0) * cost[nr, nc] * f)
    return csr_matrix((w, (src, dst)), shape=(rows * cols, rows * cols))


def dijkstra_cost(cost: np.ndarray, start, goal) -> float:
    cols = cost.shape[1]
    return float(dijkstra(scipy_graph(cost), indices=start[0] * cols + start[1])[goal[0] * cols + goal[1]])


@pytest.mark.parametrize("seed", range(4))
def test_the_one_search_matches_scipy_dijkstra_forward_and_reverse_with_direction_factors(seed):
    """grid_search.search (behind the geodesics, A*, the oracle and the experts) against scipy's Dijkstra on
    the same graph: costs from a source, costs to a target over direction-dependent steps, and links that
    walk a path of exactly that cost."""
    rng = np.random.default_rng(seed)
    cost = rng.choice([1.0, 1.0, 1.0, 2.5, np.inf], size=(25, 30))
    factors = rng.uniform(1.0, 3.0, size=(8, *cost.shape))
    free = np.argwhere(np.isfinite(cost))
    src = tuple(free[rng.integers(len(free))])
    flat = src[0] * cost.shape[1] + src[1]
    for f in (None, factors):
        graph = scipy_graph(cost, f)
        fwd, pred = search(cost, src, factors=f)
        np.testing.assert_allclose(fwd.ravel(), dijkstra(graph, indices=flat), rtol=1e-12)
        back, nxt = search(cost, src, factors=f, reverse=True)
        np.testing.assert_allclose(back.ravel(), dijkstra(graph.T.tocsr(), indices=flat), rtol=1e-12)
        far = tuple(np.unravel_index(np.nanargmax(np.where(np.isfinite(back), back, np.nan)), cost.shape))
        walk = follow(nxt, cost.shape, far)
        assert walk[0] == far and walk[-1] == src
        flat_walk = [r * cost.shape[1] + c for r, c in walk]
        steps = sum(graph[a, b] for a, b in zip(flat_walk, flat_walk[1:], strict=False))
        assert steps == pytest.approx(back[far], rel=1e-12)
        path = follow(pred, cost.shape, far)[::-1]
        assert path[0] == src and path[-1] == far


@pytest.mark.parametrize("seed", range(6))
def test_astar_costs_equal_dijkstra_on_random_grids(seed):
    rng = np.random.default_rng(seed)
    cost = rng.choice([1.0, 1.0, 1.0, 2.5, np.inf], size=(30, 40))
    free = np.argwhere(np.isfinite(cost))
    for _ in range(5):
        a, b = (tuple(free[i]) for i in rng.integers(len(free), size=2))
        total, path = astar(cost, a, b)
        expected = dijkstra_cost(cost, a, b)
        assert total == pytest.approx(expected) if np.isfinite(expected) else path is None
        if path is not None:
            assert path[0] == a and path[-1] == b
            assert all(np.isfinite(cost[p]) for p in path)
            assert all(max(abs(p[0] - q[0]), abs(p[1] - q[1])) == 1 for p, q in zip(path, path[1:], strict=False))


def test_no_path_is_reported():
    cost = np.ones((20, 20))
    cost[:, 10] = np.inf
    total, path = astar(cost, (5, 2), (5, 15))
    assert path is None and total == math.inf


def test_inflation_keeps_the_path_away_from_obstacles():
    grid = np.zeros((60, 60), np.int8)
    grid[20:40, 28:32] = 100  # a pillar
    res = plan_on_map(grid, (0.0, 0.0), 0.05, (0.5, 1.5), (2.5, 1.5), inflation_m=0.23)
    assert res.found
    occ = np.argwhere(grid == 100) * 0.05 + 0.025
    d = np.min(np.linalg.norm(res.path[1:-1, None, ::-1] - occ[None], axis=2), axis=1)
    assert d.min() > 0.23 - 0.05  # within a cell of the inflation radius
    cost = costs_from_map(grid, 0.05, 0.23)
    assert not np.isfinite(cost[30, 30]) and not np.isfinite(cost[30, 26]) and np.isfinite(cost[30, 20])


def test_unknown_cells_are_traversable_but_dearer():
    grid = np.full((40, 40), -1, np.int8)
    grid[:, :3] = 0
    cost = costs_from_map(grid, 0.05, 0.1, unknown_cost=3.0)
    assert cost[10, 1] == 1.0 and cost[10, 20] == 3.0
    assert plan_on_map(grid, (0, 0), 0.05, (0.05, 0.05), (1.5, 1.5), 0.1).found


def test_a_clearance_cost_keeps_the_path_in_the_middle_of_a_room():
    """Along a wall, the paper's A* hugs the inflation; with a clearance cost the path keeps the band away."""
    grid = np.zeros((40, 80), np.int8)
    grid[:2, :] = grid[-2:, :] = 100  # a 2 m wide room, walls along y = 0 and y = 2
    start, goal = (0.5, 0.4), (3.5, 0.4)  # both near the lower wall
    hug = plan_on_map(grid, (0.0, 0.0), 0.05, start, goal, inflation_m=0.23)
    keep = plan_on_map(grid, (0.0, 0.0), 0.05, start, goal, inflation_m=0.23, clearance_cost=3.0, clearance_band=0.5)
    assert hug.found and keep.found
    assert np.median(hug.path[:, 1]) < 0.45 and np.median(keep.path[:, 1]) > 0.75
    cost = costs_from_map(grid, 0.05, 0.23, clearance_cost=3.0, clearance_band=0.5)
    assert cost[20, 40] == 1.0 and 1.0 < cost[6, 40] <= 4.0 and not np.isfinite(cost[3, 40])


def test_a_blank_spot_cost_sends_the_next_plan_the_other_way_round_an_obstacle():
    """stack.blank_cost: cells near a spot where a forward step blanked the view cost more, so A* takes the other
    way round a pillar where there is one, and the same way where there is none (a cost, never a wall)."""
    from toolkit.planning.stack import spot_costs

    grid = np.zeros((60, 60), np.int8)
    grid[25:35, 25:35] = 100  # a pillar between start and goal, ways round it above and below
    start, goal, inflation = (0.4, 1.5), (2.6, 1.5), 0.2
    plain = plan_on_map(grid, (0.0, 0.0), 0.05, start, goal, inflation)
    side = np.sign(np.median(plain.path[:, 1]) - 1.5)  # the side the paper's A* goes round
    spot = (1.5, 1.5 + side * 0.55)  # on that side of the pillar
    extra = spot_costs(grid.shape, (0.0, 0.0), 0.05, [spot], 10.0, 0.3)
    assert extra[int(spot[1] / 0.05), 30] == 10.0 and extra[5, 5] == 0.0
    other = plan_on_map(grid, (0.0, 0.0), 0.05, start, goal, inflation, extra_cost=extra)
    assert plain.found and other.found and np.sign(np.median(other.path[:, 1]) - 1.5) == -side
    corridor = np.zeros((20, 60), np.int8)
    corridor[:6, :] = corridor[-6:, :] = 100  # one way only: the plan goes through the spot anyway
    through = plan_on_map(
        corridor,
        (0.0, 0.0),
        0.05,
        (0.3, 0.5),
        (2.7, 0.5),
        0.1,
        extra_cost=spot_costs((20, 60), (0, 0), 0.05, [(1.5, 0.5)], 10.0, 0.3),
    )
    assert through.found and np.abs(through.path[:, 0] - 1.5).min() < 0.05


def test_waypoint_is_0_6_m_along_the_path_or_the_goal():
    path = np.array([[0.0, 0.0], [0.4, 0.0], [0.4, 2.0]])
    w = local_waypoint(path, 0.0, 0.0, 0.0, (0.4, 2.0))
    assert w.xy == pytest.approx([0.4, 0.2]) and not w.is_goal
    assert w.distance == pytest.approx(math.hypot(0.4, 0.2))
    near = local_waypoint(path, 0.4, 1.6, math.pi / 2, (0.4, 2.0))
    assert near.is_goal and near.xy == pytest.approx([0.4, 2.0]) and near.angle == pytest.approx(0.0, abs=1e-9)
    assert point_along(path, 10.0) == pytest.approx([0.4, 2.0])


def test_angles_wrap_to_minus_pi_pi():
    assert wrap_angle(3 * math.pi / 2) == pytest.approx(-math.pi / 2)
    assert wrap_angle(-3 * math.pi / 2) == pytest.approx(math.pi / 2)
    w = local_waypoint(np.array([[0, 0], [-1.0, -0.01]]), 0.0, 0.0, math.pi - 0.01, (-1.0, -0.01))
    assert -math.pi <= w.angle < math.pi and abs(w.angle) < 0.05


def test_rollout_matches_the_env_kinematics():
    from toolkit.sim.kinematics import Pose2D, integrate_arc

    traj = rollout(1.0, 2.0, 0.3, np.array([0.1]), np.array([0.4]), 0.5, 0.1)
    env = integrate_arc(Pose2D(1.0, 2.0, 0.3), 0.1, 0.4, 0.5, 5)
    assert traj[0] == pytest.approx(env)


@pytest.mark.parametrize("seed", range(5))
def test_dwa_never_picks_a_colliding_velocity(seed):
    rng = np.random.default_rng(seed)
    grid = np.zeros((80, 80), np.int8)
    for _ in range(12):  # random boxes around the robot at (2, 2)
        r, c = rng.integers(5, 75, 2)
        grid[r : r + rng.integers(2, 8), c : c + rng.integers(2, 8)] = 100
    grid[36:45, 36:45] = 0
    robot = RobotConfig()
    dwa = DWA(robot)
    nav = NavMapView(grid, (0.0, 0.0), 0.05)
    yaw = float(rng.uniform(-math.pi, math.pi))
    goal = np.array([2.0, 2.0]) + rng.uniform(-1.5, 1.5, 2)
    wp = local_waypoint(None, 2.0, 2.0, yaw, goal)
    inp = LocalPlannerInput(obs={}, pose=(2.0, 2.0, yaw), waypoint=wp, navmap=nav, velocity=(0.1, 0.0))
    e = dwa.evaluate(inp)
    v, w = dwa.act(inp)
    occ = np.argwhere(grid == 100)[:, ::-1] * 0.05 + 0.025
    traj = rollout(2.0, 2.0, yaw, np.array([v]), np.array([w]), dwa.cfg.horizon, dwa.cfg.sim_dt)[0]
    d = np.linalg.norm(traj[:, None, :2] - occ[None], axis=2).min()
    assert d > robot.radius  # the chosen trajectory never touches an occupied cell
    bad = ~e["admissible"]
    assert np.all(e["score"][bad] == -np.inf)


class _Always(LocalPlanner):
    """A driver that always turns left (and counts its calls)."""

    def __init__(self):
        self.calls = 0

    def act(self, inp):
        self.calls += 1
        return Action.TURN_LEFT

    def step_info(self):
        return {"mode": "normal"}


def test_driver_noise_replaces_a_share_of_the_actions_seeded_by_episode():
    from types import SimpleNamespace

    from toolkit.planning.noise import NOISE_MODE, NoisyDriver

    def env(episode_id):
        return SimpleNamespace(unwrapped=SimpleNamespace(episode=SimpleNamespace(episode_id=episode_id)))

    def drive(prob, episode_id, steps=400):
        inner = _Always()
        d = NoisyDriver(inner, prob, seed=3, env=env(episode_id), collision_free=False)
        d.reset()
        acts, modes = [], []
        for _ in range(steps):
            acts.append(d.act(None))
            modes.append(d.step_info()["mode"])
        assert inner.calls == steps  # the driver still decides every frame
        return acts, modes, d.stats()["noise_steps"]

    acts, modes, _ = drive(0.0, "a")
    assert set(acts) == {Action.TURN_LEFT} and set(modes) == {"normal"}
    acts, modes, noisy = drive(0.25, "a")
    assert 70 <= noisy <= 130 and modes.count(NOISE_MODE) == noisy
    assert {Action.FORWARD, Action.TURN_RIGHT} <= set(acts) and Action.BACKWARD not in acts
    assert all(a == Action.TURN_LEFT for a, m in zip(acts, modes, strict=True) if m != NOISE_MODE)
    assert drive(0.25, "a")[0] == acts and drive(0.25, "b")[0] != acts  # seeded by (seed, episode id)
    with pytest.raises(ValueError, match="discrete"):
        NoisyDriver(DWA(RobotConfig()), 0.1, 0, env("a"))


def test_collision_free_driver_noise_never_drives_into_a_wall():
    """Facing a wall 2 cm beyond what one forward step reaches: free noise turns (or lets the driver act),
    collision-blind noise drives forward into it on about a third of its draws."""
    from types import SimpleNamespace

    from toolkit.planning.noise import NOISE_MODE, NoisyDriver
    from toolkit.scenes.rooms import box_room
    from toolkit.sim.kinematics import CollisionWorld, Pose2D

    robot = RobotConfig()
    spec = box_room(4.0, 3.0)
    pose = Pose2D(3.95 - robot.radius - 0.05, 1.5, 0.0)  # a forward step is 0.1 m
    base = SimpleNamespace(
        episode=SimpleNamespace(episode_id="a"),
        cfg=SimpleNamespace(robot=robot),
        collision_world=CollisionWorld(spec, robot.height),
        pose=pose,
    )

    def draws(collision_free: bool) -> list:
        d = NoisyDriver(_Always(), 1.0, seed=0, env=SimpleNamespace(unwrapped=base), collision_free=collision_free)
        d.reset()
        out = []
        for _ in range(60):
            out.append((d.act(None), d.step_info()["mode"]))
        return out

    free = draws(True)
    assert Action.FORWARD not in {a for a, _ in free} and {m for _, m in free} == {NOISE_MODE}
    assert Action.TURN_RIGHT in {a for a, _ in free}
    assert 10 <= sum(a == Action.FORWARD for a, _ in draws(False)) <= 35
