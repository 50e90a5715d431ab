"""The local-planner interface: DWA, the oracle and the PPO mode policies all answer ``act``."""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np

from toolkit.planning.astar import clearance_map
from toolkit.planning.path import Waypoint


@dataclass
class NavMapView:
    """A 2D navigation map: int8 cells (-1 unknown, 0 free, 100 occupied), rows = y; origin = lower-left."""

    grid: np.ndarray
    origin: tuple[float, float]
    resolution: float

    @cached_property
    def clearance(self) -> np.ndarray:
        """Distance (m) to the nearest occupied cell; computed once per view, shared by A* and DWA."""
        return clearance_map(self.grid, self.resolution)


@dataclass
class LocalPlannerInput:
    obs: dict[str, np.ndarray]  # the env observation (rgb, depth, pointgoal)
    pose: tuple[float, float, float]  # (x, y, yaw) in the map frame, from the SLAM (or ground truth)
    waypoint: Waypoint
    navmap: NavMapView | None = None
    perception: Any = None  # the stack's Perception of this frame (features, tracking state)
    velocity: tuple[float, float] = (0.0, 0.0)  # the last commanded (v, omega)
    goal: tuple[float, float] | None = None  # the PointGoal in the map frame (end-to-end policies, shield.patience)
    landmarks: np.ndarray | None = None  # map-frame points the tracker can match (planners with needs_landmarks)
    T_map_camera: np.ndarray | None = None  # the camera pose (optical frame) behind ``pose``


@dataclass
class StepFeedback:
    """What followed the last action, seen from the new frame (read by learning planners)."""

    perception: Any  # the stack's Perception of the new frame
    obs: dict[str, np.ndarray]
    waypoint: Waypoint  # the held waypoint, re-expressed from the new pose
    reached: bool  # within the waypoint radius of the held waypoint
    collided: bool
    tracking_failure: bool
    local_end: bool  # the local-planner episode ended: reached, k steps, or the PointGoal task ended
    task_end: bool
    success: bool = False  # the PointGoal task ended in success
    env_reward: float = 0.0  # the env's own (habitat-style) reward of the step


class LocalPlanner(ABC):
    """Maps what the robot knows to an action of the env's ``action_mode``.

    The navigation loop keeps a waypoint for up to ``waypoint_hold`` steps (a *local-planner episode*,
    paper: k = 15 for the PPO modes) or until the robot is within ``waypoint_radius`` of it; 1 means
    replanning every step (DWA).
    """

    action_mode: str = "discrete"
    waypoint_hold: int = 1
    waypoint_radius: float = 0.2

    def reset(self) -> None:  # noqa: B027 (an optional hook: most planners keep no episode state)
        """Called at the start of every PointGoal episode."""

    @abstractmethod
    def act(self, inp: LocalPlannerInput) -> Any:
        """The next action: an ``Action`` (discrete mode) or ``(v, omega)`` (velocity mode)."""

    def feedback(self, fb: StepFeedback) -> None:  # noqa: B027 (only learning planners listen)
        """Called after every step with its consequences (before the next ``act``)."""

    def overruled(self, action: Any) -> None:  # noqa: B027 (only planners that follow a plan listen)
        """Called when a wrapper (the shield, :mod:`toolkit.planning.shielded`) took ``action`` instead of the one
        ``act`` returned."""

    def step_info(self) -> dict[str, Any]:
        """What the planner decided this step, for recorders (e.g. its mode and the last reward)."""
        return {}

    def stats(self) -> dict[str, Any]:
        """Per-episode statistics for the outcome record (e.g. steps per mode)."""
        return {}
