"""The Safe expert (``planner: expert``): the paper's switching (Table 1) on what the robot's camera sees,
with the view-aware plan of :mod:`toolkit.experts.lattice` acting in every mode (``planner: lattice``,
the default; the greedy mode experts act where no plan has an action) or, with ``planner: field``, the
session-5 expert: feature-aware A* on the ground-truth map + the three mode experts.

Privileged: it reads the simulator's pose, obstacles and the scene's trackability map, and renders views
at poses the robot has not reached; the mode switch reads the frame's d_min and N_track exactly as
Safe-Nav's does. It is the upper bound that Safe-Nav is
compared with; the shortest-path oracle (``planner: oracle``) stays as it is for comparison.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import Field

from toolkit.config import StrictModel
from toolkit.errors import DataError
from toolkit.experts.field import CostField, FieldConfig
from toolkit.experts.lattice import LatticeConfig, LatticePlanner, Plan, ViewCounts
from toolkit.experts.modes import ExpertConfig, ModeExperts
from toolkit.planning.local import LocalPlanner, LocalPlannerInput
from toolkit.planning.path import WAYPOINT_DISTANCE
from toolkit.planning.trackability import ViewProbe, map_key
from toolkit.rl.modes import Mode, ModeSwitch, SwitchConfig
from toolkit.rl.rewards import depth_stats
from toolkit.robot import Action
from toolkit.scenes.trackability import FILE_NAME, TrackabilityConfig, TrackabilityMap
from toolkit.sim.kinematics import Pose2D
from toolkit.slam.config import ORBConfig

STUCK_STEPS = 12  # moved less than 0.1 m in this many steps: back up (as the oracle does)
BACKUP_STEPS = 3


class SafeExpertConfig(StrictModel):
    """The Safe expert's path cost, mode experts and switching."""

    planner: str = Field(
        "lattice",
        pattern="^(lattice|field)$",
        description="lattice: view-aware Hybrid A* over (x, y, heading) with rendered views (docs/planning.md); "
        "field: the planar feature-aware cost field with the greedy mode experts (session-5 expert)",
    )
    lattice: LatticeConfig = LatticeConfig()
    path: FieldConfig = FieldConfig()
    experts: ExpertConfig = ExpertConfig()
    switch: SwitchConfig = SwitchConfig()
    far: float = Field(10.0, gt=0, description="m: depth beyond which d_min counts as far (the camera's far plane)")


def load_scene_trackability(dataset_dir: str | Path, spec, robot, orb: ORBConfig | None = None) -> TrackabilityMap:
    """A scene's trackability map from a generated dataset, checked against the scene, camera and extractor
    settings it must have been built with (a stale or missing map is a :class:`DataError`)."""
    dataset_dir = Path(dataset_dir)
    meta_path = dataset_dir / "dataset.json"
    try:
        tcfg = TrackabilityConfig.model_validate(json.loads(meta_path.read_text())["config"].get("trackability", {}))
    except (OSError, ValueError, KeyError) as e:
        raise DataError(f"{meta_path} is missing or unreadable ({e}); regenerate with `safenav generate`") from e
    key = map_key(spec, robot, orb or ORBConfig(), tcfg)
    return TrackabilityMap.load(dataset_dir / "scenes" / spec.scene_id / FILE_NAME, expected_key=key)


_SCENE_VIEWS: dict[tuple, ViewCounts] = {}
_SCENE_VIEWS_KEPT = 4


def scene_views(scene_id: str, tmap: TrackabilityMap, grid, heading_bins: int) -> ViewCounts:
    """The view counts of a scene, shared by the planners of all its episodes in this process (the
    prediction is computed once and every rendered view is kept); the last few scenes are kept."""
    key = (scene_id, tmap.key, heading_bins, grid.shape)
    if key not in _SCENE_VIEWS:
        while len(_SCENE_VIEWS) >= _SCENE_VIEWS_KEPT:
            _SCENE_VIEWS.pop(next(iter(_SCENE_VIEWS)))
        _SCENE_VIEWS[key] = ViewCounts(tmap, grid, heading_bins)
    return _SCENE_VIEWS[key]


class SafeExpertPlanner(LocalPlanner):
    """The Safe expert as a local planner (it ignores the loop's waypoint and reads ground truth)."""

    def __init__(self, env, dataset_dir: str | Path, cfg: SafeExpertConfig | None = None):
        self.env, self.dataset_dir = env, Path(dataset_dir)
        self.cfg = cfg or SafeExpertConfig()
        self._tmaps: dict[str, TrackabilityMap] = {}
        self.switch = ModeSwitch(
            self.cfg.switch, (Mode.NORMAL, Mode.COLLISION_AVOIDANCE, Mode.TRACKING_FAILURE_AVOIDANCE)
        )
        self.experts: ModeExperts | None = None
        self.field: CostField | None = None
        self.last_mode: Mode | None = None

    def reset(self) -> None:
        base = self.env.unwrapped
        spec, robot = base.scene_spec, base.cfg.robot
        if spec.scene_id not in self._tmaps:
            self._tmaps[spec.scene_id] = load_scene_trackability(self.dataset_dir, spec, robot)
        tmap = self._tmaps[spec.scene_id]
        views = None
        if self.cfg.planner == "lattice" or self.cfg.experts.views == "rendered":
            views = scene_views(spec.scene_id, tmap, base.gt_map, self.cfg.lattice.heading_bins)
            views.render_fn = ViewProbe(None, robot, ORBConfig(), env=self.env).rendered_view
            self._renders0 = views.renders
        self.experts = ModeExperts(base.gt_map, base.collision_world, robot, tmap, self.cfg.experts, views)
        goal = base.episode.goal.position[:2]
        self.field = CostField(base.gt_map, robot.radius, goal, tmap, self.cfg.path)
        self.switch.reset()
        self._history: list[tuple[float, float]] = []
        self._backing = 0
        self._last_action: Action | None = None
        self._mode_steps = {m.value: 0 for m in self.switch.enabled}
        self.last_mode = None
        self.lattice: LatticePlanner | None = None
        self._plan: Plan | None = None
        self._plan_i, self._expected = 0, None
        self._lattice_stats = {"plans": 0, "expansions": 0, "incomplete_plans": 0, "fallback_steps": 0}
        if self.cfg.planner == "lattice":
            ep = base.episode
            self.lattice = LatticePlanner(base.gt_map, robot, goal, ep.goal.radius, views, self.cfg.lattice)

    def mode_for(self, inp: LocalPlannerInput, pose: Pose2D) -> Mode:
        d_min, _ = depth_stats(inp.obs["depth"], self.cfg.far)
        goal = self.env.unwrapped.episode.goal.position
        near_goal = math.hypot(goal[0] - pose.x, goal[1] - pose.y) <= WAYPOINT_DISTANCE
        return self.switch.update(d_min, inp.perception.n_features, near_goal)

    def act(self, inp: LocalPlannerInput) -> Action:
        base = self.env.unwrapped
        pose = Pose2D(base.pose.x, base.pose.y, base.pose.yaw)
        mode = self.mode_for(inp, pose)
        self.last_mode = mode
        self._mode_steps[mode.value] += 1
        action = self._lattice_action(pose) if self.lattice is not None else None
        if action is None:
            if self.lattice is not None:
                self._lattice_stats["fallback_steps"] += 1
            action = self._mode_expert_action(pose, mode)
        self._last_action = action
        return action

    def _mode_expert_action(self, pose: Pose2D, mode: Mode) -> Action:
        """The session-5 expert: back up when stuck, else the greedy expert of the mode."""
        action = self._unstuck(pose)  # in any mode: stuck for STUCK_STEPS, back up
        if action is not None:
            return action
        if mode == Mode.COLLISION_AVOIDANCE:
            return self.experts.collision_avoidance(pose, self.field, prefer=self._last_action)
        if mode == Mode.TRACKING_FAILURE_AVOIDANCE:
            return self.experts.tracking_failure_avoidance(pose, self.field)
        return self.experts.normal(pose, self.field)

    def _on_plan(self, pose: Pose2D) -> bool:
        if self._plan is None or self._plan_i >= len(self._plan.actions):
            return False
        if self._expected is None:
            return True
        e = self._expected
        dyaw = abs((pose.yaw - e.yaw + math.pi) % (2 * math.pi) - math.pi)
        return math.hypot(pose.x - e.x, pose.y - e.y) < 0.01 and dyaw < math.radians(0.5)

    def _lattice_action(self, pose: Pose2D) -> Action | None:
        """The next action of the view-aware plan, replanning when the robot left it, it ran out, or the
        rendered views ahead contradict it; None when no plan has an action (the mode experts act)."""
        lat, cfg = self.lattice, self.cfg.lattice
        fresh = not self._on_plan(pose) or lat.contradicted(self._plan, cfg.verify_steps, self._plan_i)
        if fresh:
            blind = int(lat.views.render(pose.x, pose.y, pose.yaw) < cfg.bad)
            self._plan = lat.plan(pose, blind)
            self._plan_i, self._expected = 0, None
            self._lattice_stats["plans"] += 1
            self._lattice_stats["expansions"] += self._plan.expansions
            self._lattice_stats["incomplete_plans"] += not self._plan.complete
        if not self._plan.actions:
            return None
        action = self._plan.actions[self._plan_i]
        if self.experts.step(pose, action)[1]:  # the exact kinematics disagree with the planning grid
            self._plan = None
            return None
        self._expected = self._plan.poses[self._plan_i]
        self._plan_i += 1
        return action

    def _unstuck(self, pose: Pose2D) -> Action | None:
        """Back up a few steps when the robot has not moved 0.1 m in STUCK_STEPS steps (e.g. at a door jamb)."""
        self._history.append((pose.x, pose.y))
        if self._backing:
            self._backing -= 1
        elif (
            len(self._history) >= STUCK_STEPS
            and np.hypot(*np.subtract(self._history[-1], self._history[-STUCK_STEPS])) < 0.1
        ):
            self._history.clear()
            self._backing = BACKUP_STEPS - 1
        else:
            return None
        return Action.BACKWARD if not self.experts.step(pose, Action.BACKWARD)[1] else None

    def step_info(self) -> dict[str, Any]:
        return {"mode": self.last_mode.value if self.last_mode is not None else ""}

    def stats(self) -> dict[str, Any]:
        out: dict[str, Any] = {"mode_steps": dict(self._mode_steps)}
        if self.lattice is not None:
            out["lattice"] = {**self._lattice_stats, "renders": self.lattice.views.renders - self._renders0}
        return out
