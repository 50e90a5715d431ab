"""The Dynamic Window Approach (Fox, Burgard and Thrun 1997), the paper's classic local planner.

Each step it samples (v, omega) in the dynamic window -- the velocities reachable within one control
period from the current ones under the acceleration limits, inside the robot's limits -- simulates
each for ``horizon`` seconds on the navigation map, drops those whose trajectory comes closer than
``radius + margin`` to an occupied cell (or cannot brake before it), and picks the best by

    G(v, omega) = heading_weight * heading + clearance_weight * clearance + velocity_weight * velocity

with each term normalised over the admissible set (heading: pi minus the angle between the final
heading and the waypoint; clearance: the trajectory's smallest distance to an obstacle, capped at
``clearance_cap``; velocity: v / v_max). It drives the env in ``action_mode="velocity"``.
"""

from __future__ import annotations

import math

import numpy as np
from pydantic import Field

from toolkit.config import StrictModel
from toolkit.geometry import wrap_angle
from toolkit.planning.local import LocalPlanner, LocalPlannerInput
from toolkit.robot import RobotConfig


class DWAConfig(StrictModel):
    acc_v: float = Field(0.4, gt=0, description="linear acceleration limit, m/s^2")
    acc_omega: float = Field(1.5, gt=0, description="angular acceleration limit, rad/s^2")
    v_samples: int = Field(7, ge=2, le=200)
    omega_samples: int = Field(15, ge=3, le=400)
    horizon: float = Field(2.0, gt=0, le=30.0, description="simulated time, s")
    sim_dt: float = Field(0.1, ge=0.01, le=1.0, description="simulation step, s")
    margin: float = Field(0.05, ge=0, description="clearance beyond the robot radius, m")
    heading_weight: float = 0.8
    clearance_weight: float = 0.2
    velocity_weight: float = 0.1
    progress_weight: float = Field(
        0.6,
        ge=0,
        description="weight of getting nearer the waypoint (a common "
        "DWA extension: without it a stop facing the waypoint can win forever)",
    )
    clearance_cap: float = Field(1.0, gt=0, description="m")
    allow_reverse: bool = Field(False, description="sample negative linear velocities")
    min_forward: float = Field(
        0.02, ge=0, description="m/s; with no admissible trajectory faster than this, rotate on the spot (recovery)"
    )


def rollout(x: float, y: float, yaw: float, v: np.ndarray, w: np.ndarray, horizon: float, dt: float) -> np.ndarray:
    """Poses (n_samples, n_steps, 3) of constant (v, w) trajectories, exact arcs."""
    t = np.arange(1, int(round(horizon / dt)) + 1) * dt
    v, w = v[:, None], w[:, None]
    th = yaw + w * t
    small = np.abs(w) < 1e-9
    safe_w = np.where(small, 1.0, w)
    xs = np.where(small, x + v * t * math.cos(yaw), x + v / safe_w * (np.sin(th) - math.sin(yaw)))
    ys = np.where(small, y + v * t * math.sin(yaw), y - v / safe_w * (np.cos(th) - math.cos(yaw)))
    return np.stack([xs, ys, np.broadcast_to(th, xs.shape)], axis=2)


class DWA(LocalPlanner):
    action_mode = "velocity"

    def __init__(self, robot: RobotConfig, config: DWAConfig | None = None):
        self.robot, self.cfg = robot, config or DWAConfig()
        self._spin = 0.0

    def candidates(self, velocity: tuple[float, float]) -> tuple[np.ndarray, np.ndarray]:
        """The sampled (v, omega) grid of the dynamic window."""
        c, r = self.cfg, self.robot
        period = r.action_duration
        v0, w0 = velocity
        v_lo = max(-r.v_max if c.allow_reverse else 0.0, v0 - c.acc_v * period)
        v_hi = min(r.v_max, v0 + c.acc_v * period)
        w_lo, w_hi = max(-r.omega, w0 - c.acc_omega * period), min(r.omega, w0 + c.acc_omega * period)
        vv, ww = np.meshgrid(np.linspace(v_lo, v_hi, c.v_samples), np.linspace(w_lo, w_hi, c.omega_samples))
        return vv.ravel(), ww.ravel()

    def evaluate(self, inp: LocalPlannerInput) -> dict[str, np.ndarray]:
        """Scores of every sampled velocity (for inspection and tests)."""
        c, r = self.cfg, self.robot
        x, y, yaw = inp.pose
        v, w = self.candidates(inp.velocity)
        traj = rollout(x, y, yaw, v, w, c.horizon, c.sim_dt)
        if inp.navmap is not None:
            field = inp.navmap.clearance
            nav = inp.navmap
            rows = np.clip(((traj[..., 1] - nav.origin[1]) // nav.resolution).astype(int), 0, field.shape[0] - 1)
            cols = np.clip(((traj[..., 0] - nav.origin[0]) // nav.resolution).astype(int), 0, field.shape[1] - 1)
            # half a cell of slack is lost to the grid: count it against the robot
            dist = field[rows, cols] - nav.resolution / 2
        else:
            dist = np.full(traj.shape[:2], np.inf)
        min_dist = dist.min(axis=1)
        free = min_dist - r.radius
        braking = v**2 / (2 * c.acc_v)
        admissible = (free > c.margin) & (braking <= np.maximum(free, 0.0) + 1e-9)
        target = inp.waypoint.xy
        final = traj[:, -1]
        heading = math.pi - np.abs(
            wrap_angle(np.arctan2(target[1] - final[:, 1], target[0] - final[:, 0]) - final[:, 2])
        )
        clearance = np.minimum(free, c.clearance_cap)
        velocity = np.abs(v) / r.v_max
        progress = -np.hypot(target[0] - final[:, 0], target[1] - final[:, 1])
        standing = (np.abs(v) < 1e-9) & (np.abs(w) < 1e-9)
        if (admissible & ~standing).any():
            admissible &= ~standing

        def norm(a):
            a = np.where(admissible, a, np.nan)
            lo, hi = np.nanmin(a) if admissible.any() else 0, np.nanmax(a) if admissible.any() else 1
            return np.nan_to_num((a - lo) / (hi - lo) if hi > lo else np.zeros_like(a))

        score = (
            c.heading_weight * norm(heading)
            + c.clearance_weight * norm(clearance)
            + c.velocity_weight * norm(velocity)
            + c.progress_weight * norm(progress)
        )
        score = np.where(admissible, score, -np.inf)
        return {
            "v": v,
            "omega": w,
            "score": score,
            "admissible": admissible,
            "min_clearance": free,
            "trajectories": traj,
        }

    def reset(self) -> None:
        self._spin = 0.0

    def act(self, inp: LocalPlannerInput) -> tuple[float, float]:
        e = self.evaluate(inp)
        forward = e["admissible"] & (e["v"] > self.cfg.min_forward)
        if not forward.any():
            # rotate recovery (as ROS move_base): no way forward, so turn on the spot at full rate, keeping
            # the direction until a forward trajectory opens (small left-right turns would dither forever)
            if self._spin == 0.0:
                self._spin = math.copysign(1.0, inp.waypoint.angle or 1.0)
            return 0.0, float(self._spin * self.robot.omega)
        self._spin = 0.0
        k = int(np.argmax(np.where(forward, e["score"], -np.inf)))
        return float(e["v"][k]), float(e["omega"][k])
