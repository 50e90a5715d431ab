"""A driver that replays a run: its recorded actions, or the actions that reproduce its trajectory.

Evaluation rows keep every action since 2026-12-18 (``actions``); older rows keep the base's (x, y) per
frame at millimetre precision. The simulator is kinematic and deterministic, so each step's action is the
one of the discrete actions whose simulated step from the true pose lands on the next recorded position:
left and right turns, forward and backward steps all end centimetres apart, so at most one fits within
``tolerance_m``. Replaying renders the very frames the run saw, so what the SLAM did with them can be
studied offline (``safenav eval CONFIG --replay``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from toolkit.errors import DataError
from toolkit.planning.local import LocalPlanner, LocalPlannerInput
from toolkit.robot import Action


class ReplayPlanner(LocalPlanner):
    """Replays one run per episode id: ``actions`` (ints for discrete, ``[v, omega]`` for velocity mode)
    or, for discrete runs recorded without them, ``trajectory`` ((x, y) of the base per frame)."""

    waypoint_hold = 1

    def __init__(self, env, runs: dict[str, dict], action_mode: str = "discrete", tolerance_m: float = 0.003):
        self.env, self.runs, self.action_mode, self.tolerance_m = env, runs, action_mode, tolerance_m
        self._run: dict | None = None
        self._step = 0

    def reset(self) -> None:
        episode_id = self.env.unwrapped.episode.episode_id
        if episode_id not in self.runs:
            raise DataError(f"no recorded run of episode {episode_id} to replay")
        self._run, self._step = self.runs[episode_id], 0
        if self._run.get("actions") is None and self.action_mode != "discrete":
            raise DataError(
                f"episode {episode_id}: a velocity-mode run without recorded actions cannot be replayed "
                "(evaluate it again: rows keep their actions now)"
            )

    def act(self, inp: LocalPlannerInput) -> Any:
        run, k = self._run, self._step
        self._step += 1
        actions = run.get("actions")
        if actions is not None:
            if k >= len(actions):
                raise DataError(f"episode {run['episode_id']}: the replay ran past the run's {len(actions)} actions")
            a = actions[k]
            return np.asarray(a, np.float32) if self.action_mode == "velocity" else Action(int(a))
        return self._action_to(run["trajectory"], k)

    def _action_to(self, trajectory: Sequence[Sequence[float]], k: int) -> Action:
        if k + 1 >= len(trajectory):
            raise DataError(f"the replay ran past the run's {len(trajectory)} recorded positions")
        base = self.env.unwrapped
        robot, target = base.cfg.robot, trajectory[k + 1]
        best, best_err = None, math.inf
        for a in Action:
            v, w = robot.velocities(a)
            pose, _, _ = base.collision_world.move(base.pose, v, w, robot.action_duration, robot.radius)
            err = math.hypot(pose.x - target[0], pose.y - target[1])
            if err < best_err:
                best, best_err = a, err
        if best_err > self.tolerance_m:
            raise DataError(
                f"step {k}: no action reaches the recorded position {list(target)} (nearest {best_err * 100:.1f} cm "
                "away): the scene, the episode's start or the robot differ from the evaluated run"
            )
        return best

    def step_info(self) -> dict[str, Any]:
        modes = (self._run or {}).get("modes") or []
        k = self._step - 1
        return {"mode": modes[k]} if 0 <= k < len(modes) and modes[k] else {}
