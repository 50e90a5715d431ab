"""One PointGoal episode of the navigation loop: SLAM -> nav map -> A* -> waypoint -> local planner -> env.

Everything the planner sees is in the robot's *map frame*: the base frame at the episode start (z up),
where the goal is given relative to the start pose, as in PointGoal. Only the metrics (and the oracle,
an upper bound by definition) read ground truth.

A waypoint is held for a *local-planner episode* of up to ``planner.waypoint_hold`` steps (paper: k)
or until the robot is within ``planner.waypoint_radius`` of it (D_wp), then A* gives the next one.
The PointGoal episode ends on success (the base within the goal radius; no STOP action), a collision,
a tracking failure (the stack reports LOST) or the step limit. When A* finds no path on the robot's
map, the goal itself becomes the waypoint (the robot heads straight for it); an episode that reaches
the step limit while its last plan had no path ends as ``no_path`` instead of ``timeout``, and
``extra["no_path_plans"]`` counts the plans that found none. One whose SLAM never initialised (no frame
tracked OK: the robot drove on no pose at all) ends as ``not_initialized`` instead of ``timeout`` or
``no_path``.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from toolkit.geometry import relative_distance_angle
from toolkit.metrics.navigation import spl
from toolkit.planning.local import LocalPlanner, LocalPlannerInput, StepFeedback
from toolkit.planning.path import Waypoint
from toolkit.planning.stack import NavStack, StackConfig


@dataclass
class EpisodeOutcome:
    episode_id: str
    scene_id: str
    outcome: str  # success | collision | tracking_failure | timeout | no_path | not_initialized
    success: bool
    steps: int
    path_length: float
    geodesic_distance: float
    spl: float
    final_distance: float
    lost_frames: int
    seconds: float
    pose_source: str
    extra: dict[str, Any] = field(default_factory=dict)


@dataclass
class StepRecord:
    """One frame of the loop, for recorders and viewers: what the robot saw and did at ``step``.

    ``action`` is None on the last frame (the one that ended the episode); ``path`` and ``navmap`` are
    set on the frames where A* planned a new waypoint; ``planner_info`` is the planner's
    ``step_info()`` (mode, reward received on arriving at this frame, ...)."""

    step: int
    t: float
    obs: dict
    info: dict
    perception: Any
    waypoint: Waypoint | None
    path: np.ndarray | None
    navmap: Any
    action: Any
    planner_info: dict[str, Any]
    stack: NavStack
    collided: bool = False
    outcome: str | None = None  # set on the last frame


def _held(wp: Waypoint, pose: tuple[float, float, float]) -> Waypoint:
    d, a = relative_distance_angle(*pose, float(wp.xy[0]), float(wp.xy[1]))
    return Waypoint(wp.xy, d, a, wp.is_goal)


def run_episode(
    env,
    episode_index: int,
    planner: LocalPlanner,
    stack_cfg: StackConfig,
    observer: Callable[[StepRecord], None] | None = None,
) -> EpisodeOutcome:
    """Run one PointGoal episode of the env's episode list; ``observer`` sees every frame."""
    base = env.unwrapped
    obs, info = env.reset(options={"episode_index": episode_index})
    ep = base.episode
    robot = base.cfg.robot
    stack = NavStack.for_episode(stack_cfg, robot, ep)
    planner.reset()
    velocity, lost, t0, outcome = (0.0, 0.0), 0, time.perf_counter(), "timeout"
    wp: Waypoint | None = None
    held_steps, terminated, collided, env_reward = 0, False, False, 0.0
    no_path_plans, last_plan_failed, initialized = 0, False, False
    max_steps = base.cfg.max_episode_steps
    step, command = 0, None  # command: the (v, omega) sent since the last frame (the SLAM's motion prior)
    while True:
        p = stack.perceive(obs, info, step * robot.action_duration, command)
        lost += p.state.value != "OK"
        initialized = initialized or p.state.value == "OK"
        task_end = terminated or p.tracking_failure or step >= max_steps
        if p.tracking_failure and not terminated:
            outcome = "tracking_failure"
        if wp is not None:
            wp = _held(wp, p.pose)
            reached = wp.distance < planner.waypoint_radius
            local_end = task_end or reached or held_steps >= planner.waypoint_hold
            success = outcome == "success"
            tf = p.tracking_failure
            fb = StepFeedback(p, obs, wp, reached, collided, tf, local_end, task_end, success, env_reward)
            planner.feedback(fb)
            if local_end:
                wp = None
        t = step * robot.action_duration
        if task_end:
            if observer is not None:
                observer(
                    StepRecord(
                        step, t, obs, info, p, None, None, None, None, planner.step_info(), stack, collided, outcome
                    )
                )
            break
        path, nav = None, None
        if wp is None:
            wp, nav, path = stack.waypoint(p, getattr(planner, "blank_spots", ()))
            held_steps = 0
            last_plan_failed = nav is not None and path is None and not wp.is_goal
            no_path_plans += last_plan_failed
        if nav is None and getattr(planner, "needs_navmap", False):
            nav = stack.map_view(p.pose[:2], stack.goal)
        marks = stack.landmarks(p) if getattr(planner, "needs_landmarks", False) else None
        inp = LocalPlannerInput(obs, p.pose, wp, nav, p, velocity, tuple(stack.goal), marks, stack.T_map_camera(p))
        action = planner.act(inp)
        if planner.action_mode == "velocity":
            velocity = tuple(float(a) for a in action)
            action = np.array(velocity, np.float32)
            command = velocity
        else:
            action = int(action)
            command = robot.velocities(action)
        if observer is not None:
            observer(StepRecord(step, t, obs, info, p, wp, path, nav, action, planner.step_info(), stack, collided))
        obs, reward, terminated, truncated, info = env.step(action)
        env_reward, collided = float(reward), bool(info["collision"])
        held_steps += 1
        step += 1
        if terminated or truncated:
            terminated = True
            outcome = "success" if info["success"] else "collision" if info["collision"] else "timeout"
    if outcome == "timeout" and last_plan_failed:
        outcome = "no_path"
    if outcome in ("timeout", "no_path") and not initialized:
        outcome = "not_initialized"
    p_len, geo = float(info["path_length"]), ep.info.geodesic_distance
    success = outcome == "success"
    return EpisodeOutcome(
        ep.episode_id,
        ep.scene_id,
        outcome,
        success,
        step,
        round(p_len, 4),
        geo,
        round(spl(success, geo, p_len), 4),
        round(float(info["distance_to_goal"]), 4),
        lost,
        round(time.perf_counter() - t0, 2),
        stack.label,
        {**planner.stats(), "no_path_plans": no_path_plans},
    )
