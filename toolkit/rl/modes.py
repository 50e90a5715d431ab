"""The movement modes, their inputs and actions, and the switching rule (paper "Movement modes", "Training").

* ``normal``: RGB + depth + o_fpm + o_dis + o_angle; forward / turn left / turn right.
* ``collision_avoidance``: depth + o_dis + o_angle; forward / turn left / turn right.
* ``tracking_failure_avoidance``: RGB + depth + o_fpm (no position input); the three plus move backward.
* ``end_to_end``: the habitat-style baseline, RGB + depth + the goal vector; forward / left / right.

The paper lists four actions and adds "move backwards" to the tracking-failure-avoidance mode only
("Different from the collision-avoidance mode, we add the <move backwards> action..."); we read this as
three actions for the other two modes (docs/policies.md).

Switching, each step: collision avoidance when d_min < Th_depth for D_depth steps in a row; else
tracking-failure avoidance when N_track < Th_points for D_points steps in a row and the waypoint is not
the goal; else normal. Collision avoidance wins when both hold: a collision ends the task at once.
"""

from __future__ import annotations

from enum import Enum

from pydantic import Field

from toolkit.config import StrictModel
from toolkit.robot import Action


class Mode(str, Enum):
    NORMAL = "normal"
    COLLISION_AVOIDANCE = "collision_avoidance"
    TRACKING_FAILURE_AVOIDANCE = "tracking_failure_avoidance"
    END_TO_END = "end_to_end"


SPATIAL_CHANNELS = {"rgb": 3, "depth": 1, "fpm": 1}

MODE_INPUTS: dict[Mode, tuple[tuple[str, ...], str | None]] = {
    # (spatial inputs, non-spatial input)
    Mode.NORMAL: (("rgb", "depth", "fpm"), "waypoint"),
    Mode.COLLISION_AVOIDANCE: (("depth",), "waypoint"),
    Mode.TRACKING_FAILURE_AVOIDANCE: (("rgb", "depth", "fpm"), None),
    Mode.END_TO_END: (("rgb", "depth"), "goal"),
}

_TURNS = (Action.FORWARD, Action.TURN_LEFT, Action.TURN_RIGHT)
MODE_ACTIONS: dict[Mode, tuple[Action, ...]] = {
    Mode.NORMAL: _TURNS,
    Mode.COLLISION_AVOIDANCE: _TURNS,
    Mode.TRACKING_FAILURE_AVOIDANCE: (*_TURNS, Action.BACKWARD),
    Mode.END_TO_END: _TURNS,
}


class SwitchConfig(StrictModel):
    """Table 1's switching thresholds."""

    th_depth: float = Field(0.3, gt=0, description="Th_depth, m: minimum depth that triggers collision avoidance")
    d_depth: int = Field(2, ge=1, description="D_depth: steps below Th_depth before switching")
    th_points: int = Field(280, ge=0, description="Th_points: ORB feature count that triggers tracking avoidance")
    d_points: int = Field(2, ge=1, description="D_points: steps below Th_points before switching")


class ModeSwitch:
    """Chooses the mode of each step from d_min and N_track with the 2-step persistence of Table 1."""

    def __init__(self, cfg: SwitchConfig, enabled: tuple[Mode, ...] = (Mode.NORMAL,)):
        self.cfg, self.enabled = cfg, enabled
        self.reset()

    def reset(self) -> None:
        self._near, self._sparse = 0, 0

    def update(self, d_min: float, n_track: int, waypoint_is_goal: bool) -> Mode:
        """The mode for this step (call once per step, in order)."""
        c = self.cfg
        self._near = self._near + 1 if d_min < c.th_depth else 0
        self._sparse = self._sparse + 1 if n_track < c.th_points else 0
        if self._near >= c.d_depth and Mode.COLLISION_AVOIDANCE in self.enabled:
            return Mode.COLLISION_AVOIDANCE
        if self._sparse >= c.d_points and not waypoint_is_goal and Mode.TRACKING_FAILURE_AVOIDANCE in self.enabled:
            return Mode.TRACKING_FAILURE_AVOIDANCE
        return self.enabled[0] if Mode.END_TO_END in self.enabled else Mode.NORMAL


def modes_with_waypoint(modes: tuple[Mode, ...], what: str) -> tuple[Mode, ...]:
    """``modes`` if each has the waypoint input that an extra input (``what``) joins, else a ValueError."""
    bad = [m.value for m in modes if MODE_INPUTS[m][1] is None]
    if bad:
        raise ValueError(f"{bad} have no waypoint input for {what} to join; use normal / collision_avoidance")
    return modes
