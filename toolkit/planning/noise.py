"""Noise injection into a recording's driver (DART, Laskey et al. 2017).

A clone of a driver errs, and its errors take it to states the driver never visits, where it has no
examples to recover from. With ``driver_noise: p`` in ``safenav record``, each frame's action is replaced
with probability p by one drawn uniformly from forward / left / right; the recording then visits the
states just off the driver's route, and expert labels (``labels: expert``) say what to do there. The
frame's ``mode`` column reads ``noise`` where the noise acted, so ``imitation.targets: driver`` leaves
those frames out.
"""

from __future__ import annotations

import zlib
from typing import Any

import numpy as np

from toolkit.planning.local import LocalPlanner, LocalPlannerInput, StepFeedback
from toolkit.robot import Action

NOISE_MODE = "noise"
NOISE_ACTIONS = (Action.FORWARD, Action.TURN_LEFT, Action.TURN_RIGHT)


class NoisyDriver(LocalPlanner):
    """``inner``'s actions, each replaced with probability ``prob`` by a random one. The draws of an episode
    come from a generator seeded by (``seed``, the episode id), so a recording does not depend on how its
    episodes are split into jobs. ``inner`` still decides every frame (its own state, e.g. the switching's
    persistence, sees every frame). With ``collision_free`` the draw is among the actions whose step does not
    collide (the simulator's obstacles at the true pose: noise is for visiting states, not for ending
    episodes on walls); where every one collides, the driver's action stands."""

    def __init__(self, inner: LocalPlanner, prob: float, seed: int, env, collision_free: bool = True):
        if inner.action_mode != "discrete":
            raise ValueError("driver noise needs a driver of discrete actions (not dwa)")
        if not 0.0 <= prob <= 1.0:
            raise ValueError(f"driver noise is a probability in [0, 1], got {prob}")
        self.inner, self.prob, self.seed, self.env = inner, prob, seed, env
        self.collision_free = collision_free
        self.waypoint_hold, self.waypoint_radius = inner.waypoint_hold, inner.waypoint_radius
        self._rng: np.random.Generator | None = None
        self._noisy = False
        self.noisy_steps = 0

    def reset(self) -> None:
        self.inner.reset()
        self._rng, self._noisy, self.noisy_steps = None, False, 0

    def act(self, inp: LocalPlannerInput) -> Action:
        action = self.inner.act(inp)
        if self._rng is None:  # the env is reset before the first act: its episode is known here
            episode_id = self.env.unwrapped.episode.episode_id
            self._rng = np.random.default_rng([self.seed, zlib.crc32(episode_id.encode())])
        self._noisy = bool(self._rng.random() < self.prob)
        if self._noisy:
            choices = self._free_actions() if self.collision_free else NOISE_ACTIONS
            pick = int(self._rng.integers(len(NOISE_ACTIONS)))  # drawn either way: the same stream of draws
            if not choices:
                self._noisy = False
                return action
            self.noisy_steps += 1
            return choices[pick % len(choices)]
        return action

    def _free_actions(self) -> tuple[Action, ...]:
        base = self.env.unwrapped
        robot = base.cfg.robot
        free = []
        for a in NOISE_ACTIONS:
            v, w = robot.velocities(a)
            if not base.collision_world.move(base.pose, v, w, robot.action_duration, robot.radius)[1]:
                free.append(a)
        return tuple(free)

    def feedback(self, fb: StepFeedback) -> None:
        self.inner.feedback(fb)

    def step_info(self) -> dict[str, Any]:
        info = dict(self.inner.step_info())
        if self._noisy:
            info["mode"] = NOISE_MODE
        return info

    def stats(self) -> dict[str, Any]:
        return {**self.inner.stats(), "noise_steps": self.noisy_steps}
