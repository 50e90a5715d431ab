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
    slam: Any = None  # the SLAM's TrackResult, when a SLAM runs
    velocity: tuple[float, float] = (0.0, 0.0)  # the last commanded (v, omega)


class LocalPlanner(ABC):
    """Maps what the robot knows to an action of the env's ``action_mode``."""

    action_mode: str = "discrete"

    def reset(self) -> None:  # noqa: B027 (an optional hook: most planners keep no episode state)
        """Called at the start of every PointGoal episode."""

    @abstractmethod
    def act(self, inp: LocalPlannerInput) -> Any:
        """The next action: an ``Action`` (discrete mode) or ``(v, omega)`` (velocity mode)."""
