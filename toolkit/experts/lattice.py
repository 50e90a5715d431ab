"""View-aware Hybrid A* in (x, y, heading) with the robot's own four actions (the Safe expert's planner).

A planar path (the cost field of :mod:`toolkit.experts.field`) says where to go but not where the camera
looks: a robot that turns towards a plain wall loses the track in three frames, and one whose way is
lined with plain walls can only keep the track by driving *backwards* while it faces texture. This
planner searches over what the robot can actually do, so the view of every state is known:

* **States** are base poses (x, y, yaw); **edges** are the four discrete actions (forward, backward,
  turn left / right on their exact arcs, the simulator's kinematics), each checked against the
  ground-truth clearance (radius + ``margin``). The closed set bins states by ``cell`` metres and
  ``heading_bins`` headings (Hybrid A*, Dolgov et al. 2008).
* **Costs**: one per action (time), ``+ view_weight x risk`` of the view after the action (risk 0 at
  ``good`` or more ORB features with depth, 1 at ``bad`` or fewer), ``+ backward_cost`` for a backward
  step. A view below ``bad`` is *blind*; at most ``max_blind_run`` blind views in a row are allowed
  (Nav-SLAM declares LOST on its third failed frame).
* **Heuristic**: the ground-truth geodesic distance to the goal in forward steps, inflated by
  ``epsilon`` (weighted A*: bounded suboptimality, far fewer expansions).
* **Views**: a prediction from the scene's trackability map (0.5 m x 12 headings, interpolated), which
  is wrong near walls, overridden by the *rendered* count wherever one is known. Rendering is lazy: after
  each search the first ``verify_steps`` views of the plan are rendered (privileged: the simulator's
  camera at that pose) and the search is repeated while they contradict the prediction (Lazy A*).
* **Overlap**: a step is blocked when the new view still sees fewer than ``min_carried`` of the features
  of the last view that was not blind (both rendered): a count says nothing of a turn past a door jamb
  that swaps the whole picture, and the SLAM tracks on what it saw a frame ago.
"""

from __future__ import annotations

import heapq
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from pydantic import Field

from toolkit.config import StrictModel
from toolkit.episodes.geodesic import GridGraph
from toolkit.robot import Action, RobotConfig
from toolkit.scenes.occupancy import OccupancyGrid
from toolkit.scenes.trackability import TrackabilityMap
from toolkit.sim.kinematics import Pose2D

ACTIONS = (Action.FORWARD, Action.TURN_LEFT, Action.TURN_RIGHT, Action.BACKWARD)


class LatticeConfig(StrictModel):
    """The Safe expert's view-aware planner (see :mod:`toolkit.experts.lattice`)."""

    cell: float = Field(0.05, gt=0, description="position bin of the closed set, m")
    heading_bins: int = Field(60, ge=8, le=360, description="heading bins of the closed set and view cache")
    margin: float = Field(0.04, ge=0, description="clearance beyond the robot radius every planned pose keeps, m")
    good: float = Field(350.0, gt=0, description="ORB features with depth at which a view costs nothing extra")
    bad: float = Field(150.0, ge=0, description="ORB features with depth below which a view is blind")
    view_weight: float = Field(3.0, ge=0, description="extra cost (in steps) of a view at or below `bad`")
    backward_cost: float = Field(0.3, ge=0, description="extra cost (in steps) of a backward step")
    max_blind_run: int = Field(1, ge=0, le=10, description="blind views in a row a plan may contain")
    min_carried: int = Field(
        100,
        ge=0,
        description="a step is blocked when fewer of the new view's features (with depth) were in the last view: "
        "a turn past a near door jamb swaps the whole picture and loses the track with 1000 features in view",
    )
    epsilon: float = Field(1.5, ge=1, description="heuristic inflation (1: optimal A*)")
    max_expansions: int = Field(40000, ge=100, le=5_000_000, description="search budget per plan")
    verify_steps: int = Field(12, ge=0, description="views of each plan rendered before it is trusted (0: none)")
    max_rounds: int = Field(10, ge=1, le=100, description="searches per plan while rendered views contradict it")


@dataclass
class Plan:
    """Actions from a start pose and the poses (and predicted feature counts) they lead to."""

    start: Pose2D
    actions: list[Action]
    poses: list[Pose2D]
    counts: list[float]
    complete: bool  # reaches the goal (False: the best partial plan within the budget)
    expansions: int


class ViewCounts:
    """Feature counts with depth per pose: rendered where known, else the trackability map's prediction
    corrected by the nearest renders.

    Bins are ``grid`` cells x ``heading_bins`` headings. A render replaces its bin's prediction and shifts
    the prediction of the bins around it (within ``spread_m`` and ``spread_bins`` headings, linearly
    less with distance) by its error, nearest render winning: a map that misses a plain wall near the
    robot is wrong for a whole patch of poses, and one render per patch then corrects it, where the
    search would otherwise try every neighbouring bin in turn.
    """

    def __init__(
        self,
        tmap: TrackabilityMap | None,
        grid: OccupancyGrid,
        heading_bins: int,
        render: Callable[[float, float, float], Any] | None = None,
        spread_m: float = 0.25,
        spread_bins: int = 2,
    ):
        self.grid, self.bins, self.render_fn = grid, heading_bins, render
        self.rendered: dict[tuple[int, int, int], int] = {}
        self.geometry: dict[tuple[int, int, int], Any] = {}  # bin -> RenderedView, where the render gave one
        self.bad_edges: set[tuple[int, int, int, int]] = set()  # see edge_key
        self.renders = 0
        rows, cols = grid.shape
        self.base = np.zeros((rows, cols, heading_bins), np.float32)
        if tmap is not None:
            rr, cc = np.nonzero(grid.clearance > 0)
            xs, ys = grid.cell_to_world(rr, cc)
            for h in range(heading_bins):
                self.base[rr, cc, h] = tmap.at(xs, ys, np.full(xs.shape, 2 * math.pi * h / heading_bins))
        self.predicted = self.base.copy()
        self._weight = np.zeros(self.base.shape, np.float16)  # of the render that set `predicted` there
        self._n = max(int(round(spread_m / grid.resolution)), 0)
        self._spread_bins = spread_bins
        d = np.arange(-self._n, self._n + 1)
        self._kernel = np.clip(1.0 - np.hypot(*np.meshgrid(d, d, indexing="ij")) / (self._n + 1), 0.0, 1.0)

    def key(self, x: float, y: float, yaw: float) -> tuple[int, int, int]:
        r, c = self.grid.world_to_cell(x, y)
        return r, c, int(round(yaw * self.bins / (2 * math.pi))) % self.bins

    def __call__(self, x: float, y: float, yaw: float) -> float:
        k = self.key(x, y, yaw)
        got = self.rendered.get(k)
        if got is not None:
            return float(got)
        r, c, h = k
        if not (0 <= r < self.base.shape[0] and 0 <= c < self.base.shape[1]):
            return 0.0
        return float(self.predicted[r, c, h])

    def known(self, x: float, y: float, yaw: float) -> bool:
        return self.key(x, y, yaw) in self.rendered

    def render(self, x: float, y: float, yaw: float) -> float:
        """The rendered count at a pose (rendered once per bin; corrects the bins around it)."""
        k = self.key(x, y, yaw)
        if k not in self.rendered:
            if self.render_fn is None:
                return self(x, y, yaw)
            got = self.render_fn(x, y, yaw)
            if isinstance(got, int | np.integer):
                self.rendered[k] = int(got)
            else:  # a RenderedView: its count and what the overlap with other views needs
                self.rendered[k] = int(got.n_depth)
                self.geometry[k] = got
            self.renders += 1
            self._spread(k, self.rendered[k])
        return float(self.rendered[k])

    @staticmethod
    def edge_key(a: tuple[int, int, int], b: tuple[int, int, int]) -> tuple[int, int, int, int]:
        """A step's key for blocking: its start in 2 x 2 cells (0.1 m) and its start and end headings, so a
        step found to swap the view is also avoided from the next few centimetres (the door jamb that
        sweeps across the camera there sweeps across it from beside there too)."""
        return a[0] // 2, a[1] // 2, a[2], b[2]

    def carried(self, a: Pose2D, b: Pose2D) -> int | None:
        """How many of the view at ``a``'s features the view at ``b`` still sees (both rendered): what a
        step from ``a`` to ``b`` leaves the SLAM to track on. None where the renders carry no geometry
        (then only the counts are judged)."""
        self.render(a.x, a.y, a.yaw)
        self.render(b.x, b.y, b.yaw)
        ga, gb = self.geometry.get(self.key(a.x, a.y, a.yaw)), self.geometry.get(self.key(b.x, b.y, b.yaw))
        return None if ga is None or gb is None else gb.sees(ga)

    def _spread(self, k: tuple[int, int, int], seen: int) -> None:
        r, c, h = k
        rows, cols, _ = self.base.shape
        if not (0 <= r < rows and 0 <= c < cols):
            return
        error = seen - float(self.base[r, c, h])
        n = self._n
        r0, r1, c0, c1 = max(r - n, 0), min(r + n + 1, rows), max(c - n, 0), min(c + n + 1, cols)
        kernel = self._kernel[r0 - r + n : r1 - r + n, c0 - c + n : c1 - c + n]
        for dh in range(-self._spread_bins, self._spread_bins + 1):
            hh = (h + dh) % self.bins
            w = kernel * (1.0 - abs(dh) / (self._spread_bins + 1))
            weight = self._weight[r0:r1, c0:c1, hh]
            nearer = w > weight
            self.predicted[r0:r1, c0:c1, hh][nearer] = self.base[r0:r1, c0:c1, hh][nearer] + error * w[nearer]
            weight[nearer] = w[nearer]


class LatticePlanner:
    """Plans action sequences to one goal in one scene (see the module docstring)."""

    def __init__(
        self,
        grid: OccupancyGrid,
        robot: RobotConfig,
        goal_xy: tuple[float, float],
        goal_radius: float,
        views: ViewCounts,
        cfg: LatticeConfig | None = None,
        extra_cost: np.ndarray | None = None,
        backward_clearance: np.ndarray | None = None,
    ):
        """Optional, grid-shaped, for planning on what a robot knows (:mod:`toolkit.experts.viewplan`):
        ``extra_cost`` (steps) is added for every step that ends on a cell (e.g. on space the robot has not
        seen); ``backward_clearance`` (m), where given, must exceed the robot radius along a backward step
        (e.g. the distance to space not seen free: the camera does not look behind)."""
        self.grid, self.robot, self.views = grid, robot, views
        self.extra_cost, self.backward_clearance = extra_cost, backward_clearance
        self.cfg = cfg or LatticeConfig()
        self.goal = (float(goal_xy[0]), float(goal_xy[1]))
        self.goal_radius = max(goal_radius - 0.05, 0.02)  # reach it with room to spare
        self.min_clear = robot.radius + self.cfg.margin
        self.step_len = robot.v_max * robot.action_duration
        mask = grid.navigable(self.min_clear)
        cell = grid.world_to_cell(*self.goal)
        if grid.in_bounds(*cell):
            mask[cell] = True
            dist, _ = GridGraph.from_mask(mask).costs_to(cell)
        else:
            dist = np.full(mask.shape, np.inf)
        self.h_steps = dist * grid.resolution / self.step_len  # forward steps to go, lower bound
        self._clear = grid.clearance
        self._velocities = {a: robot.velocities(a) for a in ACTIONS}

    # ---- kinematics ---------------------------------------------------------------------------------
    def successor(self, pose: Pose2D, action: Action) -> Pose2D | None:
        """The pose after ``action`` when every sub-pose keeps the planning clearance, else None.

        The arc of :func:`~toolkit.sim.kinematics.integrate_arc` at its two sub-step ends, in scalar arithmetic
        (the same operations in the same order, so the same poses): the search calls this for every action of
        every expansion, and numpy's per-call cost on two points was most of the planner's time."""
        v, w = self._velocities[action]
        dur = self.robot.action_duration
        sin0, cos0 = math.sin(pose.yaw), math.cos(pose.yaw)
        behind = self.backward_clearance if action == Action.BACKWARD else None
        rows, cols = self._clear.shape
        res, (ox, oy) = self.grid.resolution, self.grid.origin
        for k in (1, 2):
            t = dur * k / 2
            yaw = pose.yaw + w * t
            if abs(w) < 1e-9:
                x, y = pose.x + v * t * cos0, pose.y + v * t * sin0
            else:
                x = pose.x + v / w * (math.sin(yaw) - sin0)
                y = pose.y - v / w * (math.cos(yaw) - cos0)
            r, c = math.floor((y - oy) / res), math.floor((x - ox) / res)  # OccupancyGrid.world_to_cell
            if not (0 <= r < rows and 0 <= c < cols):
                return None
            if self._clear[r, c] <= self.min_clear:
                return None
            if behind is not None and behind[r, c] <= self.robot.radius:
                return None
        return Pose2D(x, y, (yaw + math.pi) % (2 * math.pi) - math.pi)

    def heuristic(self, x: float, y: float) -> float:
        r, c = self.grid.world_to_cell(x, y)
        if not (0 <= r < self.h_steps.shape[0] and 0 <= c < self.h_steps.shape[1]):
            return math.inf
        return float(self.h_steps[r, c])

    def risk(self, count: float) -> float:
        cfg = self.cfg
        return min(max((cfg.good - count) / max(cfg.good - cfg.bad, 1e-6), 0.0), 1.0)

    def at_goal(self, pose: Pose2D) -> bool:
        return math.hypot(pose.x - self.goal[0], pose.y - self.goal[1]) <= self.goal_radius

    # ---- search -------------------------------------------------------------------------------------
    def search(self, start: Pose2D, blind_run: int = 0, max_blind_run: int | None = None) -> Plan:
        """One weighted A* from ``start`` (``blind_run``: blind views just before it). Returns the plan to
        the goal, or the partial plan that got closest (by heuristic) within the budget."""
        cfg = self.cfg
        limit = cfg.max_blind_run if max_blind_run is None else max_blind_run
        # node: (pose, blind_run, parent index, action, count, g)
        nodes: list[tuple[Pose2D, int, int, Action | None, float, float]] = [(start, blind_run, -1, None, 0.0, 0.0)]
        heap = [(cfg.epsilon * self.heuristic(start.x, start.y), 0)]
        best_g: dict[tuple, float] = {}
        closest, closest_h = 0, self.heuristic(start.x, start.y)
        expansions = 0
        while heap and expansions < cfg.max_expansions:
            _, i = heapq.heappop(heap)
            pose, run, _, _, _, g = nodes[i]
            if self.at_goal(pose):
                return self._plan(nodes, i, True, expansions)
            key_here = self.views.key(pose.x, pose.y, pose.yaw)
            expansions += 1
            for a in ACTIONS:
                nxt = self.successor(pose, a)
                if nxt is None:
                    continue
                h = self.heuristic(nxt.x, nxt.y)
                if not math.isfinite(h):
                    continue
                count = self.views(nxt.x, nxt.y, nxt.yaw)
                nrun = run + 1 if count < cfg.bad else 0
                if nrun > limit:
                    continue
                g2 = g + 1.0 + cfg.view_weight * self.risk(count) + (cfg.backward_cost if a == Action.BACKWARD else 0.0)
                if self.extra_cost is not None:
                    g2 += float(self.extra_cost[self.grid.world_to_cell(nxt.x, nxt.y)])
                key_next = self.views.key(nxt.x, nxt.y, nxt.yaw)
                if self.views.bad_edges and self.views.edge_key(key_here, key_next) in self.views.bad_edges:
                    continue
                key = (*key_next, min(nrun, 1))
                if best_g.get(key, math.inf) <= g2:
                    continue
                best_g[key] = g2
                nodes.append((nxt, nrun, i, a, count, g2))
                heapq.heappush(heap, (g2 + cfg.epsilon * h, len(nodes) - 1))
                if h < closest_h:
                    closest, closest_h = len(nodes) - 1, h
        return self._plan(nodes, closest, False, expansions)

    @staticmethod
    def _plan(nodes, i: int, complete: bool, expansions: int) -> Plan:
        actions, poses, counts = [], [], []
        while nodes[i][2] >= 0:
            pose, _, parent, action, count, _ = nodes[i]
            actions.append(action)
            poses.append(pose)
            counts.append(count)
            i = parent
        return Plan(nodes[i][0], actions[::-1], poses[::-1], counts[::-1], complete, expansions)

    def contradicted(self, plan: Plan, steps: int, start: int = 0) -> bool:
        """Render ``steps`` views of the plan from its ``start``-th; whether any rendered count changes
        that view's cost class (blind or not) or its risk by more than a quarter, or a step keeps fewer
        than ``min_carried`` of its view's features in the last view that was not blind (that step is
        then blocked: after a blind view the SLAM has to find the new view in what it saw before it)."""
        bad = False
        end = start + steps
        before = plan.poses[start - 1] if start > 0 else plan.start
        anchor = before
        for pose, predicted in zip(plan.poses[start:end], plan.counts[start:end], strict=False):
            seen = self.views.render(pose.x, pose.y, pose.yaw)
            blind = seen < self.cfg.bad
            if blind != (predicted < self.cfg.bad) or abs(self.risk(seen) - self.risk(predicted)) > 0.25:
                bad = True
            carried = self.views.carried(anchor, pose) if self.cfg.min_carried and not blind else None
            if carried is not None and carried < self.cfg.min_carried:
                a, b = self.views.key(before.x, before.y, before.yaw), self.views.key(pose.x, pose.y, pose.yaw)
                self.views.bad_edges.add(self.views.edge_key(a, b))
                bad = True
            before = pose
            if not blind:
                anchor = pose
        return bad

    def plan(self, start: Pose2D, blind_run: int = 0) -> Plan:
        """Search, render the first views of the result, and search again while they contradict it.
        When no plan keeps the blind-run limit, the best plan without it is returned (marked incomplete
        if it does not reach the goal either)."""
        plan = None
        for _ in range(self.cfg.max_rounds):
            plan = self.search(start, blind_run)
            if not plan.actions or not self.contradicted(plan, self.cfg.verify_steps):
                break
        if plan is None or not plan.complete:
            relaxed = self.search(start, blind_run, max_blind_run=10**6)
            if relaxed.complete or plan is None or not plan.actions:
                plan = relaxed
        return plan
