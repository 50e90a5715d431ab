"""Any discrete local planner behind the nav-map shield (:mod:`toolkit.planning.shield`).

The policy planner ranks every action of its mode by the network's probabilities and lets the shield take the first
that keeps the margin (``toolkit.rl.planner``). A planner that gives one action (the view planner, the oracle, the
Safe expert) is ranked here: its action first, then the rest of ``actions`` in their order. Where the shield takes
another action, the planner is told (:meth:`LocalPlanner.overruled`), so one that follows a plan replans.
"""

from __future__ import annotations

from typing import Any

from toolkit.errors import ConfigError
from toolkit.planning.local import LocalPlanner, LocalPlannerInput, StepFeedback
from toolkit.planning.shield import ActionShield
from toolkit.robot import Action

SHIELD_ORDER = (Action.FORWARD, Action.TURN_LEFT, Action.TURN_RIGHT)  # the normal mode's actions


class ShieldedPlanner(LocalPlanner):
    """``inner``'s actions checked by ``shield`` (the nav map's obstacles, and its undo / view rules where set)."""

    needs_navmap = True

    def __init__(self, inner: LocalPlanner, shield: ActionShield, actions: tuple[Action, ...] = SHIELD_ORDER):
        if inner.action_mode != "discrete":
            raise ConfigError(
                f"the shield checks discrete actions; {type(inner).__name__} drives {inner.action_mode}: "
                "leave shield.enabled false for it"
            )
        self.inner, self.shield, self.actions = inner, shield, tuple(actions)
        self.waypoint_hold, self.waypoint_radius = inner.waypoint_hold, inner.waypoint_radius

    @property
    def needs_landmarks(self) -> bool:
        return bool(getattr(self.inner, "needs_landmarks", False)) or self.shield.needs_landmarks

    @property
    def blank_spots(self) -> list[tuple[float, float, float]]:
        """Where the shield undid a forward step that blanked the view (for ``stack.blank_cost``)."""
        return self.shield.blank_spots

    def reset(self) -> None:
        self.inner.reset()
        self.shield.reset()

    def act(self, inp: LocalPlannerInput) -> Action:
        self.shield.note_progress(inp.pose, inp.goal)  # shield.patience: the view's rules rest in a bold spell
        wanted = self.inner.act(inp)
        ranked = self.shield.bold_ranking(inp.waypoint.angle) or [wanted] + [a for a in self.actions if a != wanted]
        n_features = inp.perception.n_features if inp.perception is not None else None
        chosen = self.shield.choose(inp.navmap, inp.pose, ranked, inp.landmarks, n_features)
        if chosen != wanted:
            self.inner.overruled(chosen)
        return chosen

    def feedback(self, fb: StepFeedback) -> None:
        self.inner.feedback(fb)

    def step_info(self) -> dict[str, Any]:
        return self.inner.step_info()

    def stats(self) -> dict[str, Any]:
        return {**self.inner.stats(), **self.shield.stats()}
