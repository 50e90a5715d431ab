"""The rewards of the three modes (paper eq. 7-24, constants from Table 1).

Each function returns its terms by name (their sum is the reward), so recorders and tests see them.

Two readings of the paper, recorded in docs/policies.md:

* eq. 11 writes ``omega2 * (alpha^{t-1} - alpha^t)`` with the signed relative angle; rewarding a
  smaller *absolute* angle is what the text asks for ("rewarded for reducing the relative angle"), so
  we use ``|alpha^{t-1}| - |alpha^t|``.
* eq. 14, 15 and 22 are written previous - current, which would punish moving away from obstacles and
  seeing more features; the text says the robot is *rewarded for increasing* the minimum / average
  depth and the feature count. We implement the stated intent: current - previous.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydantic import Field

from toolkit.config import StrictModel


class RewardConfig(StrictModel):
    """Table 1."""

    r_wp: float = Field(20.0, description="R_wp: reaching the local waypoint")
    d_wp: float = Field(0.2, gt=0, description="D_wp, m: the waypoint is reached within this radius")
    w1: float = Field(50.0, description="omega_1: change of the distance to the waypoint, per m")
    w2: float = Field(1.0, description="omega_2: change of the relative angle, per rad")
    r_co: float = Field(20.0, description="R_CO: collision")
    r_tf: float = Field(20.0, description="R_TF: tracking failure")
    w3: float = Field(50.0, description="omega_3: change of the minimum depth, per m")
    w4: float = Field(60.0, description="omega_4: change of the average depth, per m")
    depth_clip: float = Field(5.0, gt=0, description="|R(mindepth) + R(avgdepth)| <= this")
    w5: float = Field(0.1, description="omega_5: change of the ORB feature count, per feature")
    feature_clip: float = Field(6.0, gt=0, description="|R(po)| <= this")
    d_back: int = Field(3, ge=1, description="D_back: backward steps in a row that are punished")
    r_back: float = Field(5.0, description="R_back: continuous backward motion")


@dataclass
class Signals:
    """What the rewards compare between two consecutive frames."""

    wp_distance: float  # o_dis to the (held) local waypoint, m
    wp_angle: float  # o_angle, rad
    d_min: float  # minimum valid depth, m
    d_avg: float  # mean valid depth, m
    n_features: int  # N_track: ORB features of the frame


def depth_stats(depth: np.ndarray, far: float) -> tuple[float, float]:
    """(d_min, d_avg) over the valid pixels of a depth image in metres (0 = invalid: farther than
    ``far`` or nearer than the camera's near plane); an image without valid pixels counts as ``far``."""
    valid = depth[depth > 0]
    if valid.size == 0:
        return far, far
    return float(valid.min()), float(valid.mean())


def normal_reward(prev: Signals, cur: Signals, collided: bool, tracking_failure: bool, c: RewardConfig) -> dict:
    """Eq. 7-13."""
    return {
        "wp": c.r_wp if cur.wp_distance < c.d_wp else 0.0,
        "ds": c.w1 * (prev.wp_distance - cur.wp_distance),
        "ag": c.w2 * (abs(prev.wp_angle) - abs(cur.wp_angle)),
        "o": -c.r_co if collided else 0.0,
        "tr": -c.r_tf if tracking_failure else 0.0,
    }


def collision_avoidance_reward(prev: Signals, cur: Signals, collided: bool, c: RewardConfig) -> dict:
    """Eq. 14-20 (depth terms: current - previous, their sum clipped to +-depth_clip)."""
    mind = c.w3 * (cur.d_min - prev.d_min)
    avgd = c.w4 * (cur.d_avg - prev.d_avg)
    total = float(np.clip(mind + avgd, -c.depth_clip, c.depth_clip))
    scale = total / (mind + avgd) if mind + avgd != 0 else 0.0  # split the clipped sum in proportion
    return {
        "mindepth": mind * scale,
        "avgdepth": avgd * scale,
        "o": -c.r_co if collided else 0.0,
        "ds": c.w1 * (prev.wp_distance - cur.wp_distance),
        "wp": c.r_wp if cur.wp_distance < c.d_wp and not collided else 0.0,
    }


def tracking_failure_reward(
    prev: Signals, cur: Signals, collided: bool, tracking_failure: bool, backward_run: int, c: RewardConfig
) -> dict:
    """Eq. 21-24 (feature term: current - previous, clipped to +-feature_clip)."""
    return {
        "po": float(np.clip(c.w5 * (cur.n_features - prev.n_features), -c.feature_clip, c.feature_clip)),
        "tr": -c.r_co if collided else -c.r_tf if tracking_failure else 0.0,
        "back": -c.r_back if backward_run >= c.d_back else 0.0,
    }
