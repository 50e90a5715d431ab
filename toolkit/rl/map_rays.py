"""A memory of the sides for the mode networks: range rays on the robot's own nav map (not in the paper).

Why: the learned modes see 57 deg ahead and remember nothing. Of Safe-Nav-IL's 66 collisions on the test
split, 47 hit an obstacle more than 28.5 deg off the heading (outside the view) and 53 hit a point that
had been in the camera's view at an earlier step, a median of 8 steps before (docs/policies.md, session
17): walls passed on the way in, a shelf turned away from. The paper names the limitation (Fig. 14b) and
suggests memory. The nav map the stack already builds from the robot's estimated poses and depth holds
those obstacles; ``count`` rays around the body read it: per bearing (evenly spaced from the heading,
counter-clockwise), the distance from the base centre to the first occupied cell, clipped to ``range_m``
and divided by it (1: nothing within reach; unknown cells count as free, as for the shield). They join the
non-spatial inputs of ``modes`` through their own FC layer (:class:`toolkit.rl.networks.ModeNetwork`).
``count: 0`` (the default) keeps the paper's inputs.
"""

from __future__ import annotations

from typing import Annotated

import numpy as np
from pydantic import Field, field_validator

from toolkit.config import StrictModel
from toolkit.planning.local import NavMapView
from toolkit.rl.modes import Mode, modes_with_waypoint

OCCUPIED = 100
FREE = 0  # the nav map's values: -1 unknown, 0 free, 100 occupied


class MapRaysConfig(StrictModel):
    """``observation.map_rays`` of a policy: off (``count: 0``) keeps the paper's observations."""

    count: Annotated[int, Field(ge=0, le=360)] = Field(0, description="rays around the body; 0: off (the paper)")
    range_m: float = Field(1.0, gt=0, le=5.0, description="m from the base centre: farther reads as 1")
    modes: tuple[Mode, ...] = Field(
        (Mode.NORMAL, Mode.COLLISION_AVOIDANCE), description="the modes whose networks read the rays"
    )

    @field_validator("modes")
    @classmethod
    def _with_nonspatial(cls, modes: tuple[Mode, ...]) -> tuple[Mode, ...]:
        return modes_with_waypoint(modes, "the rays")

    def used_by(self, mode: Mode) -> int:
        """The rays ``mode``'s network reads (0: none)."""
        return self.count if mode in self.modes else 0


def map_rays(nav: NavMapView | None, pose: tuple[float, float, float], cfg: MapRaysConfig) -> np.ndarray:
    """(count,) float32 in [0, 1]: per bearing, the distance to the first occupied cell / ``range_m``."""
    out = np.ones(cfg.count, np.float32)
    if nav is None or cfg.count == 0:
        return out
    x, y, yaw = pose
    step = nav.resolution / 2
    s = np.arange(1, int(np.ceil(cfg.range_m / step)) + 1) * step  # distances sampled along each ray
    bearings = yaw + 2 * np.pi * np.arange(cfg.count) / cfg.count
    px = x + np.cos(bearings)[:, None] * s[None]
    py = y + np.sin(bearings)[:, None] * s[None]
    rows = np.floor((py - nav.origin[1]) / nav.resolution).astype(int)
    cols = np.floor((px - nav.origin[0]) / nav.resolution).astype(int)
    h, w = nav.grid.shape
    inside = (rows >= 0) & (rows < h) & (cols >= 0) & (cols < w)
    hit = np.zeros(rows.shape, bool)
    hit[inside] = nav.grid[rows[inside], cols[inside]] == OCCUPIED
    first = np.where(hit.any(1), hit.argmax(1), -1)
    d = np.where(first >= 0, s[np.maximum(first, 0)] - step / 2, cfg.range_m)  # the cell edge, within step / 2
    return (np.clip(d, 0.0, cfg.range_m) / cfg.range_m).astype(np.float32)
