"""The view-aware planner (``planner: view``): the Safe expert's plan over what the robot can do, on what it
knows.

The Safe expert keeps the track by planning over (x, y, heading) with the views it renders: it drives
backwards while it faces texture, and turns the way that keeps texture in view (test split: SR 0.97,
where every method that turns towards its waypoint loses the track in the apartments with plain walls).
This planner runs the same search (:class:`toolkit.experts.lattice.LatticePlanner`) on the robot's own
knowledge, every step:

* **obstacles**: the SLAM's nav map with the obstacles of every frame's depth laid over it (unknown space is
  free, at ``unknown_cost`` extra steps per pose on it); a backward step keeps the body on space seen free
  (the camera looks ahead only);
* **views**: the features the robot's :class:`~toolkit.experts.texture_map.TextureMap` predicts there,
  from the keypoints it has seen on the surfaces it has looked at (``unknown_points`` per ray into space
  it has never seen);
* **heuristic**: the distance to the goal on the nav map, in forward steps.

It executes the first action of the plan and plans again from the next frame (receding horizon), so a
surface that turns out plain the first time it comes into view changes the next plan. No ground truth is
read: the pose and map are the SLAM's, the goal is the PointGoal.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from pydantic import Field
from scipy import ndimage

from toolkit.config import StrictModel
from toolkit.experts.lattice import LatticeConfig, LatticePlanner, ViewCounts
from toolkit.experts.texture_map import TextureMap
from toolkit.planning.astar import FREE, UNKNOWN
from toolkit.planning.local import LocalPlanner, LocalPlannerInput, NavMapView
from toolkit.robot import Action, RobotConfig
from toolkit.scenes.occupancy import OccupancyGrid
from toolkit.sim.kinematics import Pose2D, integrate_arc
from toolkit.slam.camera import PinholeCamera
from toolkit.slam.config import NavMapConfig


def _default_lattice() -> LatticeConfig:
    # no renders to verify against (verify_steps 0, min_carried 0); a per-step budget, as the plan is redone
    # a wider margin than the expert's 0.04 m: the pose and the map are estimates
    return LatticeConfig(max_expansions=3000, verify_steps=0, min_carried=0, margin=0.08)


class ViewPlannerConfig(StrictModel):
    """``view`` of a ``planner: view`` method (see :mod:`toolkit.experts.viewplan`)."""

    lattice: LatticeConfig = Field(default_factory=_default_lattice)
    rays: int = Field(64, ge=4, le=1024, description="rays across the field of view of a predicted view")
    unknown_points: float = Field(
        0.0, ge=0, description="features a ray into space the robot has never seen is counted as (0: none)"
    )
    unknown_cost: float = Field(3.0, ge=0, description="extra cost (steps) of a planned pose on an unknown cell")
    clearance_cost: float = Field(
        0.0,
        ge=0,
        description="extra cost (steps) of a planned pose at the margin, falling linearly to 0 at clearance_band "
        "beyond it: plans keep away from what the map shows (0: the margin alone, as the Safe expert)",
    )
    clearance_band: float = Field(0.25, gt=0, description="m beyond the margin where the clearance cost ends")
    reverse_into_unknown: bool = Field(
        False,
        description="let a backward step take the body into space the robot has not seen free (the camera looks "
        "ahead only; true: only the nav map's obstacles bound it, which collided in 8 of 10 val runs)",
    )
    replan_every: int = Field(
        4,
        ge=1,
        le=100,
        description="steps a plan is followed before the next one (sooner when a view or the map contradicts it)",
    )
    calibrate: bool = Field(
        True,
        description="scale the predictions by this frame's feature count over the prediction for its own pose (the "
        "rays sample a far wall sparsely, and the extractor's cap bounds what a frame can find)",
    )


class PredictedViews:
    """The view counts the lattice reads (:class:`~toolkit.experts.lattice.ViewCounts`' interface), predicted
    from the texture map for one nav map, one value per (cell, heading bin)."""

    edge_key = staticmethod(ViewCounts.edge_key)

    def __init__(self, tex: TextureMap, nav: NavMapView, robot: RobotConfig, cfg: ViewPlannerConfig):
        self.tex, self.nav, self.cfg = tex, nav, cfg
        self.scale = 1.0
        self.bins = cfg.lattice.heading_bins
        self.forward = robot.camera.mount_forward
        self.bad_edges: set = set()
        self._cache: dict[tuple[int, int, int], float] = {}

    def key(self, x: float, y: float, yaw: float) -> tuple[int, int, int]:
        res, (ox, oy) = self.nav.resolution, self.nav.origin
        h = int(round(yaw * self.bins / (2 * math.pi))) % self.bins
        return int(math.floor((y - oy) / res)), int(math.floor((x - ox) / res)), h

    def calibrate(self, pose: Pose2D, n_now: int, least: float) -> None:
        """Scale every prediction by this frame's real count over the prediction for its own pose (within
        0.5-4; not where the prediction there is below ``least``: a ratio of two small counts says nothing)."""
        here = self(pose.x, pose.y, pose.yaw)
        if n_now > 0 and here >= least:
            self.scale = float(np.clip(n_now / here, 0.5, 4.0))
            self._cache.clear()

    def __call__(self, x: float, y: float, yaw: float) -> float:
        k = self.key(x, y, yaw)
        got = self._cache.get(k)
        if got is None:
            cam = (x + self.forward * math.cos(yaw), y + self.forward * math.sin(yaw))
            got = self.scale * self.tex.predict(self.nav, cam, yaw, self.cfg.rays, self.cfg.unknown_points)
            self._cache[k] = got
        return got


class ViewPlanner(LocalPlanner):
    """Plans over (x, y, heading) with predicted views every step (see the module docstring)."""

    needs_navmap = True
    needs_landmarks = True

    def __init__(self, env, robot: RobotConfig, cfg: ViewPlannerConfig | None = None):
        self.env, self.robot = env, robot
        self.cfg = cfg or ViewPlannerConfig()
        self.camera = PinholeCamera.from_config(robot.camera)
        self.reset()

    def reset(self) -> None:
        cam = self.robot.camera
        band = tuple(b * cam.mount_height for b in NavMapConfig().band)  # the nav map's obstacle heights
        self.tex = TextureMap(self.camera, math.radians(cam.hfov_deg), cam.far, band)
        self._stats = {"plans": 0, "expansions": 0, "incomplete_plans": 0, "fallback_steps": 0, "contradicted": 0}
        self._predicted: float | None = None
        self._errors: list[float] = []
        self._plan: list[tuple[Action, float]] = []  # the rest of the plan: (action, predicted count after it)
        self._followed = 0

    def _goal_radius(self) -> float:
        return float(self.env.unwrapped.episode.goal.radius)  # the task's success radius, not ground truth

    def act(self, inp: LocalPlannerInput) -> Action:
        nav, lat_cfg = inp.navmap, self.cfg.lattice
        n_now = 0 if inp.landmarks is None else len(inp.landmarks)
        surprise = False
        if self._predicted is not None:
            self._errors.append(abs(self._predicted - n_now))
            surprise = self._predicted >= lat_cfg.bad > n_now  # planned on a view that turned out blind
            self._predicted = None
        if nav is None or inp.goal is None or inp.T_map_camera is None:
            self._stats["fallback_steps"] += 1
            self._plan = []
            return self._turn_to(inp.waypoint.angle)
        marks = inp.landmarks if inp.landmarks is not None else np.zeros((0, 3))
        self.tex.update(nav, inp.obs["depth"], inp.T_map_camera, marks)
        nav = self.tex.merged(nav)
        start = Pose2D(*inp.pose)
        min_clear = self.robot.radius + lat_cfg.margin
        keep = (
            self._plan
            and self._followed < self.cfg.replan_every
            and not surprise
            and self._sweep_clearance(nav, start, self._plan[0][0]) > min_clear
        )
        self._stats["contradicted"] += bool(self._plan) and surprise
        if not keep:
            self._plan = self._new_plan(inp, nav, start, n_now)
            self._followed = 0
        if not self._plan:
            self._stats["fallback_steps"] += 1
            return self._clearest(nav, start)
        action, self._predicted = self._plan.pop(0)
        self._followed += 1
        return action

    def overruled(self, action: Action) -> None:
        """The shield took another action: the plan no longer starts where the robot will be; plan anew."""
        self._plan, self._predicted = [], None

    def _new_plan(self, inp: LocalPlannerInput, nav: NavMapView, start: Pose2D, n_now: int) -> list:
        lat_cfg = self.cfg.lattice
        views = PredictedViews(self.tex, nav, self.robot, self.cfg)
        if self.cfg.calibrate:
            views.calibrate(start, n_now, lat_cfg.bad / 3)
        grid = OccupancyGrid(nav.clearance, nav.resolution, nav.origin)
        extra = np.where(nav.grid == UNKNOWN, self.cfg.unknown_cost, 0.0)
        if self.cfg.clearance_cost:
            beyond = (nav.clearance - self.robot.radius - lat_cfg.margin) / self.cfg.clearance_band
            extra = extra + self.cfg.clearance_cost * np.clip(1.0 - beyond, 0.0, 1.0)
        behind = None
        if not self.cfg.reverse_into_unknown:
            behind = ndimage.distance_transform_edt(nav.grid == FREE) * nav.resolution
        blind = int(n_now < lat_cfg.bad)
        for cfg in (lat_cfg, lat_cfg.model_copy(update={"margin": 0.0})):  # no margin: to leave a tight spot
            lattice = LatticePlanner(
                grid, self.robot, inp.goal, self._goal_radius(), views, cfg, extra_cost=extra, backward_clearance=behind
            )
            plan = lattice.plan(start, blind)
            if plan.actions:
                break
        self._stats["plans"] += 1
        self._stats["expansions"] += plan.expansions
        self._stats["incomplete_plans"] += not plan.complete
        return list(zip(plan.actions, plan.counts, strict=True))

    def _turn_to(self, angle: float) -> Action:
        return Action.TURN_LEFT if angle > 0 else Action.TURN_RIGHT

    def _sweep_clearance(self, nav: NavMapView, pose: Pose2D, action: Action) -> float:
        """The least nav-map clearance (m) of the base along one action's arc."""
        clear, res, (ox, oy) = nav.clearance, nav.resolution, nav.origin
        v, w = self.robot.velocities(action)
        pts = integrate_arc(pose, v, w, self.robot.action_duration, 4)
        r = np.clip(np.floor((pts[:, 1] - oy) / res).astype(int), 0, clear.shape[0] - 1)
        c = np.clip(np.floor((pts[:, 0] - ox) / res).astype(int), 0, clear.shape[1] - 1)
        return float(clear[r, c].min())

    def _clearest(self, nav: NavMapView, pose: Pose2D) -> Action:
        """Where no plan has an action (the robot is closer to a mapped obstacle than its radius): the turn
        whose sweep keeps the most clearance on the nav map (a turn keeps the view changing slowly)."""
        return max((Action.TURN_LEFT, Action.TURN_RIGHT), key=lambda a: self._sweep_clearance(nav, pose, a))

    def step_info(self) -> dict[str, Any]:
        return {"mode": "view"}

    def stats(self) -> dict[str, Any]:
        err = float(np.mean(self._errors)) if self._errors else None
        return {"view_planner": {**self._stats, "view_error_mean": None if err is None else round(err, 1)}}
