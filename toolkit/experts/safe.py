"""The Safe expert (``planner: expert``): feature-aware A* on the ground-truth map + the three mode
experts, switched by the paper's rules (Table 1) on what the robot's camera sees.

Privileged: it reads the simulator's pose, obstacles and the scene's trackability map; the mode switch
reads the frame's d_min and N_track exactly as Safe-Nav's does. It is the upper bound that Safe-Nav is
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
from toolkit.experts.modes import ExpertConfig, ModeExperts
from toolkit.planning.local import LocalPlanner, LocalPlannerInput
from toolkit.planning.path import WAYPOINT_DISTANCE
from toolkit.planning.trackability import map_key
from toolkit.rl.modes import Mode, ModeSwitch, SwitchConfig
from toolkit.rl.rewards import depth_stats
from toolkit.scenes.trackability import FILE_NAME, TrackabilityConfig, TrackabilityMap
from toolkit.sim.kinematics import Pose2D
from toolkit.sim.robot import Action
from toolkit.slam.config import ORBConfig

STUCK_STEPS = 12  # moved less than 0.1 m in this many steps: back up (as the oracle does)
BACKUP_STEPS = 3


class SafeExpertConfig(StrictModel):
    """The Safe expert's path cost, mode experts and switching."""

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
        self.experts = ModeExperts(base.gt_map, base.collision_world, robot, tmap, self.cfg.experts)
        goal = base.episode.goal.position[:2]
        self.field = CostField(base.gt_map, robot.radius, goal, tmap, self.cfg.path)
        self.switch.reset()
        self._history: list[tuple[float, float]] = []
        self._backing = 0
        self._last_action: Action | None = None
        self._mode_steps = {m.value: 0 for m in self.switch.enabled}
        self.last_mode = None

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
        action = self._unstuck(pose)  # in any mode: stuck for STUCK_STEPS, back up
        if action is None and mode == Mode.COLLISION_AVOIDANCE:
            action = self.experts.collision_avoidance(pose, self.field, prefer=self._last_action)
        elif action is None and mode == Mode.TRACKING_FAILURE_AVOIDANCE:
            action = self.experts.tracking_failure_avoidance(pose, self.field)
        elif action is None:
            action = self.experts.normal(pose, self.field)
        self._last_action = action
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
        return {"mode_steps": dict(self._mode_steps)}
