"""A collision shield for discrete-action local planners: an action whose swept body would touch an
obstacle on the robot's own navigation map is replaced by the next-best one that keeps clear.

Why (a departure from the paper, off by default): the learned modes see 57 deg ahead and remember
nothing, and the clones' collisions were side swipes — in the 25 val runs of ``bc-labels-more``, 14
collisions, the nearest obstacle at the collision 36-91 deg off the heading in 12 of them, outside the
camera's view (the paper's own Fig. 14b limitation, where it suggests memory). The SLAM's nav map is
that memory: walls seen on the way in are on it. The shield uses only what the robot has (its
estimated pose and map), never the ground truth, and changes nothing where the map shows no obstacle
within reach of the next ``steps`` actions.

The view check (``view_points``, also off by default) does for the SLAM what the margin does for the body:
an action is replaced when, after ``view_steps`` repeats of it, fewer than ``view_points`` of the points the
tracker matches now (this frame's keypoints with depth, :meth:`NavStack.landmarks`) would stay in the camera's
view. Why: the geometric normal mode reads no texture, and in the val runs it lost the track within 1-3
frames of the view turning sparse, before tracking-failure avoidance could act. Measured on val it turned
lost tracks into stalls (docs/policies.md, session 21), so it stays off in the selected methods.

Undoing a blank turn (``undo_blank``, off by default): the lost tracks of the shielded policies came turning on
the spot, the ORB count falling from its cap of 1,000 to nearly none in one 12 deg turn, which no count
threshold sees coming. The SLAM reports such a frame RECENTLY_LOST and only the third failed frame LOST, so
turning straight back shows the tracked view again; the undone turn is then left out for a few steps so the
policy finds another way. With ``undo_forward`` a forward step that blanked the view is undone by a step back.

The progress watchdog (``patience``, off by default): after ``patience`` steps in which the estimated pose came no
PROGRESS_M nearer the goal than ever before, ``bold_steps`` bold steps follow, in which the view's rules (undo,
held back, stuck) rest and the planner drives with the margin alone (``bold: normal``: the normal mode wherever the
switching picks another; ``reverse``: backing towards the waypoint). Why: a timeout fails as a lost track or a
collision does, and the selection's timeouts on flat-valwide were exact cycles of these rules (session 29); measured,
the spells lost the track within a few steps instead (docs/policies.md, session 30), so it stays off.
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np
from pydantic import Field

from toolkit.config import StrictModel
from toolkit.geometry import se2_to_matrix
from toolkit.planning.local import NavMapView
from toolkit.robot import Action, RobotConfig
from toolkit.se3 import inv, transform
from toolkit.sim.kinematics import Pose2D, integrate_arc
from toolkit.slam.camera import PinholeCamera
from toolkit.slam.config import TrackingConfig

SUBSTEP_M = 0.02  # swept-body sampling along an action's arc
ESCAPE_CLEAR = 3  # trapped: most_steps with escape backs up until an action of the mode clears this many repeats
UNDO_SPOT_M, UNDO_SPOT_DEG = 0.05, 6.0  # undo_repeats: two steps start from the same spot within these (a turn: 12 deg)
STUCK_WINDOW = 36  # stuck_revisits counts the returns to a spot among this many last steps
PROGRESS_M = 0.25  # patience: a step counts as progress where the goal is this much nearer than ever before
REVERSE_CONE_DEG = 20.0  # bold: reverse steps back once the waypoint is this near straight behind


class ShieldConfig(StrictModel):
    """``shield`` of a policy method: off keeps the paper's behaviour."""

    enabled: bool = Field(False, description="replace actions that would hit a mapped obstacle (not in the paper)")
    margin: float = Field(
        0.02, ge=0.0, le=0.5, description="free space, m, the swept body must keep from mapped obstacles"
    )
    steps: int = Field(1, ge=1, le=10, description="repeats of the action whose sweep is checked")
    escape: bool = Field(
        False,
        description="where no action of the mode keeps margin, back up if that keeps more (the robot's fourth "
        "action, which the normal and collision-avoidance modes do not have: their turns also drive 0.05 m "
        "forward, so facing a wall closely every one of their actions closes the gap)",
    )
    view_points: int = Field(
        0,
        ge=0,
        description="the view check: an action after view_steps repeats of which fewer of this frame's keypoints "
        "with depth would stay in view is replaced by the policy's next choice that keeps both margin and view "
        "(0: off; Table 1's th_points is 280)",
    )
    view_steps: int = Field(2, ge=1, le=10, description="repeats of the action whose end view is checked")
    undo_blank: int = Field(
        0,
        ge=0,
        description="undo a turn that blanked the view: where this frame has fewer ORB features, the one before had "
        "as many or more and the last action was a turn, turn back (the frame after shows the view the track was "
        "on: one RECENTLY_LOST frame, not a loss) and leave that turn out for undo_hold steps (0: off)",
    )
    undo_hold: int = Field(4, ge=0, le=50, description="steps the undone turn is not taken again")
    undo_forward: bool = Field(
        False,
        description="with undo_blank, a forward step that blanked the view is undone too, by a step back (its exact "
        "inverse, over space just crossed; the modes' turns drive forward, so turning back is not), and forward is "
        "left out for undo_hold steps (evaluation only: the normal and collision-avoidance modes lack backward)",
    )
    undo_repeats: int = Field(
        0,
        ge=0,
        le=100,
        description="with undo_blank, the same step from the same spot (within UNDO_SPOT_M and UNDO_SPOT_DEG) is "
        "undone at most this many times; after that the blank step stands (0: no limit; where the held-out step is "
        "the only one that keeps the margin the policy takes it again at once, and the robot rocked in place "
        "until the episode timed out)",
    )
    undo_handover: bool = Field(
        False,
        description="with undo_blank, the steps after an undo (undo_hold of them) are the tracking-failure-avoidance "
        "mode's where the switching would pick normal (the mode that learnt to keep the features in view; the "
        "switching gave it no step there, the undo having restored the view at once)",
    )
    held_back: bool = Field(
        False,
        description="with undo_blank: where the only actions that keep the margin over all steps are held out by "
        "an undo, step back (where that keeps the margin over one repeat) instead of taking the undone step again "
        "at once (in a corridor, forward alone kept the margin and the robot rocked forward and back at a blank "
        "view until the episode timed out); the held steps back leave room for a turn and the next plan",
    )
    stuck_revisits: int = Field(
        0,
        ge=0,
        le=STUCK_WINDOW,
        description="where a step starts from the same spot (within UNDO_SPOT_M and UNDO_SPOT_DEG) for the Nth time "
        "among the last STUCK_WINDOW steps, the spot joins the blank spots, so the stack's blank_cost prices the "
        "cells ahead of it in the next plans and the waypoint can move to another way round (0: off; the "
        "deterministic policy and shield can repeat one cycle of turns and escapes to the step limit)",
    )
    stuck_hold: bool = Field(
        False,
        description="with stuck_revisits: the action last taken from the spot is held out for undo_hold steps, as an "
        "undone turn is (the plan's new waypoint did not change what the shield's trapped rules chose there)",
    )
    patience: int = Field(
        0,
        ge=0,
        le=1000,
        description="the progress watchdog: after this many steps in which the estimated pose came no PROGRESS_M "
        "nearer the goal than ever before, the next bold_steps steps are bold: the normal mode acts wherever the "
        "switching would pick another, and the undo, held-back and stuck rules are suspended; only the margin (and "
        "trapped / escape) stands (0: off; a timeout fails as a lost track or a collision does, and 20 of the "
        "selection's 27 timeouts on flat-valwide were exact cycles of normal, avoidance and shield steps)",
    )
    bold_steps: int = Field(30, ge=1, le=500, description="with patience: how many steps a bold spell lasts")
    bold: str = Field(
        "normal",
        pattern="^(normal|reverse)$",
        description="with patience, what drives a bold spell: normal = the normal mode (towards the waypoint, the "
        "camera ahead); reverse = back towards the waypoint, the camera facing away from it: turn until the waypoint "
        "lies within REVERSE_CONE_DEG behind, then step back (the Safe expert's way past a featureless stretch: "
        "facing the goal showed a blank wall and lost the track within three frames)",
    )
    trapped: str = Field(
        "most_space",
        pattern="^(most_space|most_steps)$",
        description="where no action keeps margin over all steps: most_space = the one whose sweep keeps the largest "
        "gap (a contact at the eighth repeat ranks with one at the first); most_steps = the policy's first choice "
        "among those that keep margin for the most whole repeats (what is closest in time is avoided first)",
    )
    view_fallback: str = Field(
        "policy",
        pattern="^(policy|most_in_view)$",
        description="where no action that keeps margin keeps view_points in view: policy = the margin's choice "
        "stands; most_in_view = the one of them that keeps the most in view",
    )


class ActionShield:
    """Checks discrete actions against a :class:`NavMapView` (occupied cells only: unknown is not an obstacle)."""

    def __init__(self, robot: RobotConfig, cfg: ShieldConfig):
        self.robot, self.cfg = robot, cfg
        self.camera = PinholeCamera.from_config(robot.camera)
        self.T_base_camera = robot.T_base_camera
        tracking = TrackingConfig()  # the depth range in which the tracker uses a keypoint
        self.depth_range = (tracking.min_depth, tracking.max_depth)
        self.overrides = 0  # actions replaced in the current episode
        self.escapes = 0  # of which backward steps out of a trap (``escape``)
        self.view_overrides = 0  # of which replaced for the view (``view_points``)
        self.undos = 0  # of which turns back out of a blank view (``undo_blank``)
        self._last: Action | None = None
        self._prev_features: int | None = None  # the ORB count of the frame the last action was chosen on
        self._held: dict[Action, int] = {}  # undone turns -> steps they stay left out
        self._last_pose: tuple[float, float, float] | None = None  # where the last action was chosen
        self._undone: list[tuple[Action, tuple[float, float, float]]] = []  # (step, its start pose) undone so far
        self._undo_age: int | None = None  # steps since the last undo
        # where the last steps began, and what was chosen there
        self._recent: deque[tuple[tuple[float, float, float], Action]] = deque(maxlen=STUCK_WINDOW)
        self.stuck = 0  # spots reported as stuck (``stuck_revisits``)
        self.watchdog = ProgressWatchdog(cfg.patience, cfg.bold_steps)
        # where a forward step blanked the view: (x, y, heading) in the map frame (m, rad), for the stack's A*
        self.blank_spots: list[tuple[float, float, float]] = []

    @property
    def needs_landmarks(self) -> bool:
        return self.cfg.view_points > 0

    def reset(self) -> None:
        self.overrides = self.escapes = self.view_overrides = self.undos = 0
        self._last, self._held, self._prev_features = None, {}, None
        self._last_pose, self._undone, self._undo_age = None, [], None
        self.blank_spots = []
        self._recent.clear()
        self.stuck = 0
        self.watchdog.reset()

    @property
    def bold(self) -> bool:
        """``patience``: whether this step falls in a bold spell (the last :meth:`note_progress` said so)."""
        return self.watchdog.bold

    def note_progress(self, pose: tuple[float, float, float], goal) -> bool:
        """``patience``: count this step's distance from the estimated pose to the goal; whether it is bold."""
        if goal is None:
            return False
        return self.watchdog.update(math.hypot(float(goal[0]) - pose[0], float(goal[1]) - pose[1]))

    def bold_ranking(self, waypoint_angle: float) -> list[Action] | None:
        """``bold: reverse`` in a bold spell: the actions in the order that backs towards a waypoint at
        ``waypoint_angle`` (rad, left positive); None where the step is not bold or ``bold`` is ``normal``."""
        if not self.bold or self.cfg.bold != "reverse":
            return None
        return reverse_ranking(waypoint_angle)

    @property
    def hands_over(self) -> bool:
        """``undo_handover``: whether this step falls in the ``undo_hold`` steps after an undo."""
        return (
            self.cfg.undo_handover
            and not self.bold
            and self._undo_age is not None
            and 1 <= self._undo_age <= self.cfg.undo_hold
        )

    def stats(self) -> dict[str, int]:
        """This episode's counts, as the planners report them (``shield_overrides`` ...)."""
        out = {"shield_overrides": self.overrides, "shield_escapes": self.escapes}
        if self.needs_landmarks:
            out["shield_view_overrides"] = self.view_overrides
        if self.cfg.undo_blank:
            out["shield_undos"] = self.undos
        if self.cfg.stuck_revisits:
            out["shield_stuck"] = self.stuck
        if self.cfg.patience:
            out["shield_bold_spells"] = self.watchdog.spells
            out["shield_bold_steps"] = self.watchdog.bold_total
        return out

    def swept(self, pose: tuple[float, float, float], action: Action, steps: int | None = None) -> np.ndarray:
        """(n, 3) poses along ``steps`` (default ``cfg.steps``) repeats of ``action`` from ``pose``."""
        v, w = self.robot.velocities(action)
        duration = self.robot.action_duration * (steps or self.cfg.steps)
        n = max(1, math.ceil(abs(v) * duration / SUBSTEP_M), math.ceil(abs(w) * duration / 0.1))
        return integrate_arc(Pose2D(*pose), v, w, duration, n)

    def free_space(
        self, nav: NavMapView, pose: tuple[float, float, float], action: Action, steps: int | None = None
    ) -> float:
        """The smallest gap, m, between the body and a mapped obstacle along the sweep of ``steps`` (default
        ``cfg.steps``) repeats of the action (inf: none mapped near)."""
        return float(self._gaps(nav, self.swept(pose, action, steps)).min())

    def safe_steps(self, nav: NavMapView, pose: tuple[float, float, float], action: Action) -> float:
        """How many of ``cfg.steps`` repeats of the action keep ``margin`` from mapped obstacles, fractional where
        the margin is lost within a repeat (``cfg.steps``: all keep it)."""
        steps = self.cfg.steps
        poses = self.swept(pose, action, steps)
        d = self._gaps(nav, poses)
        bad = np.flatnonzero(d < self.cfg.margin)
        return float(steps) if len(bad) == 0 else steps * bad[0] / len(poses)

    def _gaps(self, nav: NavMapView, poses: np.ndarray) -> np.ndarray:
        """Per pose, the gap, m, between the body and the nearest mapped obstacle (inf off the map)."""
        field = nav.clearance
        rows = ((poses[:, 1] - nav.origin[1]) // nav.resolution).astype(int)
        cols = ((poses[:, 0] - nav.origin[0]) // nav.resolution).astype(int)
        inside = (rows >= 0) & (rows < field.shape[0]) & (cols >= 0) & (cols < field.shape[1])
        d = np.full(len(poses), math.inf)
        # half a cell of slack is lost to the grid: count it against the robot (as DWA does)
        d[inside] = field[rows[inside], cols[inside]] - nav.resolution / 2 - self.robot.radius
        return d

    def in_view(self, pose: tuple[float, float, float], action: Action, landmarks: np.ndarray) -> int:
        """How many of ``landmarks`` (n, 3 map-frame points) the camera sees after ``view_steps`` repeats of
        ``action`` from ``pose`` (in front within the tracker's depth range and inside the image; no occlusion)."""
        if len(landmarks) == 0:
            return 0
        end = self.swept(pose, action, self.cfg.view_steps)[-1]
        pc = transform(inv(se2_to_matrix(*end) @ self.T_base_camera), landmarks)
        near, far = self.depth_range
        cam = self.camera
        uv = cam.project(pc[(pc[:, 2] > near) & (pc[:, 2] < far)])
        inside = (uv[:, 0] >= 0) & (uv[:, 0] < cam.width) & (uv[:, 1] >= 0) & (uv[:, 1] < cam.height)
        return int(inside.sum())

    def choose(
        self,
        nav: NavMapView | None,
        pose: tuple[float, float, float],
        ranked: list[Action],
        landmarks: np.ndarray | None = None,
        n_features: int | None = None,
    ) -> Action:
        """The first of ``ranked`` (the policy's preference order) that keeps ``margin``; where none does, the
        one that keeps the most (with ``escape``, backward where it keeps more than any of them, even when
        ``ranked`` lacks it); without a map, the margin is not checked.

        With ``view_points`` and ``landmarks``, an action that keeps margin is replaced only by another that keeps
        margin and the view; where none does, the margin's choice stands (``view_fallback: policy``) or the one
        of them that keeps the most in view does (``most_in_view``): the view never overrules the body.

        With ``undo_blank`` and ``n_features`` (this frame's ORB count), a turn that took the count from at least
        ``undo_blank`` to below it is turned back where that keeps margin, and is then left out of ``ranked`` for
        ``undo_hold`` steps."""
        if not ranked:
            raise ValueError("the shield needs at least one action to choose from")
        here = (float(pose[0]), float(pose[1]), float(pose[2]))
        stuck_rule = self.cfg.stuck_revisits and not self.bold
        if stuck_rule:
            self._note_revisit(here)
        if self.bold:  # the view's rules are suspended: the margin alone
            self._held, self._prev_features = {}, None
            chosen = self._choose(nav, pose, ranked, None, None)
        else:
            chosen = self._choose(nav, pose, ranked, landmarks, n_features)
        if stuck_rule:
            self._recent.append((here, chosen))
        self.overrides += chosen != ranked[0]
        self._last, self._last_pose = chosen, tuple(pose)
        self._held = {a: n - 1 for a, n in self._held.items() if n > 1}
        if self._undo_age is not None:
            self._undo_age += 1
        return chosen

    def _choose(self, nav, pose, ranked: list[Action], landmarks, n_features: int | None) -> Action:
        back = _OPPOSITE_TURN.get(self._last)
        if self.cfg.undo_forward and self._last == Action.FORWARD:
            back = Action.BACKWARD
        # the turn blanked the view: this frame is below the threshold and the one it turned from was not (after
        # turning back onto a view that stayed sparse, nothing is undone again: no rocking between two views)
        was_seen, self._prev_features = self._prev_features, n_features
        blank = (
            self.cfg.undo_blank
            and n_features is not None
            and n_features < self.cfg.undo_blank
            and was_seen is not None
            and was_seen >= self.cfg.undo_blank
        )
        # one step back, checked over one step: it undoes a step, it does not set a course
        allowed = (back in ranked or back == Action.BACKWARD) and self._may_undo()
        if blank and allowed and (nav is None or self.free_space(nav, pose, back, 1) >= self.cfg.margin):
            self.undos += 1
            self._undone.append((self._last, self._last_pose))
            if self._last == Action.FORWARD:  # the stack's A* can price the spot (``stack.blank_cost``)
                self.blank_spots.append((float(pose[0]), float(pose[1]), float(pose[2])))
            self._undo_age = 0  # counted up as this step is chosen: the next step is the first after the undo
            if self.cfg.undo_hold:
                self._held[self._last] = self.cfg.undo_hold + 1  # counted down after this step too
            return back
        if self.cfg.trapped == "most_steps":
            # held-out turns make way only where another action keeps the margin: the body before the view
            free = [a for a in ranked if a not in self._held]
            ranked = free + [a for a in ranked if a in self._held]
        else:
            ranked = [a for a in ranked if a not in self._held] or ranked
        gaps = [self.free_space(nav, pose, a) if nav is not None else math.inf for a in ranked]
        keep = [a for a, gap in zip(ranked, gaps, strict=True) if gap >= self.cfg.margin]
        if self._backs_out_of_held(nav, pose, keep):
            self.escapes += 1
            return Action.BACKWARD
        if keep:
            chosen = keep[0]
        elif self.cfg.trapped == "most_steps" and nav is not None:
            return self._least_trapped(nav, pose, ranked)
        else:
            chosen = ranked[int(np.argmax(gaps))]
        if keep and self.needs_landmarks and landmarks is not None:
            seen = [self.in_view(pose, a, landmarks) for a in keep]
            sighted = [a for a, n in zip(keep, seen, strict=True) if n >= self.cfg.view_points]
            if sighted:
                best = sighted[0]
            else:
                best = keep[int(np.argmax(seen))] if self.cfg.view_fallback == "most_in_view" else chosen
            self.view_overrides += best != chosen
            chosen = best
        trapped = not keep and self.cfg.escape and Action.BACKWARD not in ranked
        if trapped and self.free_space(nav, pose, Action.BACKWARD) > max(gaps):
            chosen = Action.BACKWARD
            self.escapes += 1
        return chosen

    def _backs_out_of_held(self, nav: NavMapView | None, pose, keep: list[Action]) -> bool:
        """``held_back``: every action that keeps the margin is held out by an undo, and a step back keeps it."""
        if not (keep and self.cfg.held_back and Action.BACKWARD not in keep):
            return False
        if not all(a in self._held for a in keep):
            return False
        return nav is None or self.free_space(nav, pose, Action.BACKWARD, 1) >= self.cfg.margin

    def _note_revisit(self, here: tuple[float, float, float]) -> None:
        """``stuck_revisits``: report this spot with the blank spots once it is the Nth return among the last
        STUCK_WINDOW steps, once per spot; the count then starts again (the cycle's other spots would follow at
        once, and the next plan needs steps to show whether it leads out). With ``stuck_hold``, the action last
        chosen here is held out from this step on."""
        before = [action for at, action in self._recent if _same_spot(here, at)]
        if 1 + len(before) < self.cfg.stuck_revisits or any(_same_spot(here, p) for p in self.blank_spots):
            return
        self.blank_spots.append(here)
        self.stuck += 1
        self._recent.clear()
        if self.cfg.stuck_hold and self.cfg.undo_hold and before:
            self._held[before[-1]] = self.cfg.undo_hold + 1  # counted down after this step too

    def _may_undo(self) -> bool:
        """``undo_repeats``: whether the last step, from where it started, was undone fewer times than that."""
        if not self.cfg.undo_repeats or self._last_pose is None:
            return True
        same = sum(action == self._last and _same_spot(self._last_pose, at) for action, at in self._undone)
        return same < self.cfg.undo_repeats

    def _least_trapped(self, nav: NavMapView, pose, ranked: list[Action]) -> Action:
        """``trapped: most_steps``: the policy's order among the actions clear for the most whole repeats (where
        none clears one, the one that goes farthest); with ``escape``, backward where no action of the mode clears
        one repeat and backward does (the modes' turns drive forward: facing a wall they all close the gap)."""
        safe = np.array([self.safe_steps(nav, pose, a) for a in ranked])
        whole = np.floor(safe)
        # once backing out, back on until an action of the mode clears ESCAPE_CLEAR repeats: one step back and
        # two turns forward is the same trap again
        needed = ESCAPE_CLEAR if self._last == Action.BACKWARD else 1
        can_escape = self.cfg.escape and Action.BACKWARD not in ranked
        if can_escape and whole.max() < needed and self.safe_steps(nav, pose, Action.BACKWARD) >= 1:
            self.escapes += 1
            return Action.BACKWARD
        # argmax takes the first of equals: the policy's order
        return ranked[int(np.argmax(whole))] if whole.max() >= 1 else ranked[int(np.argmax(safe))]


class ProgressWatchdog:
    """``patience`` / ``bold_steps``: after ``patience`` steps without coming PROGRESS_M nearer the goal than the best
    so far, ``bold_steps`` bold steps; the count then starts again from where the spell ended (0 patience: never)."""

    def __init__(self, patience: int, bold_steps: int):
        self.patience, self.bold_steps = patience, bold_steps
        self.reset()

    def reset(self) -> None:
        self.best = math.inf  # the nearest the goal has been
        self.idle = 0  # steps since it was
        self.left = 0  # bold steps left in this spell, this one included
        self.spells = self.bold_total = 0

    @property
    def bold(self) -> bool:
        return self.left > 0

    def update(self, distance: float) -> bool:
        """Count a step taken at ``distance`` m from the goal; whether it is bold."""
        if self.left > 0:
            self.left -= 1
            if self.left == 0:  # the spell is over: patience again, from here
                self.best, self.idle = distance, 0
        if distance < self.best - PROGRESS_M or self.best == math.inf:
            self.best, self.idle = distance, 0
        elif self.left == 0:
            self.idle += 1
            if self.patience and self.idle > self.patience:
                self.left, self.idle = self.bold_steps, 0
                self.spells += 1
        self.bold_total += self.left > 0
        return self.left > 0


def reverse_ranking(waypoint_angle: float) -> list[Action]:
    """Backing towards a waypoint at ``waypoint_angle`` (rad, left positive): a step back where it lies within
    REVERSE_CONE_DEG of straight behind, else the turn that brings it there (turning left swings the back left
    too); the shield takes the first that keeps the margin."""
    behind = math.remainder(waypoint_angle - math.pi, 2 * math.pi)  # the waypoint's bearing from the back
    turn = Action.TURN_LEFT if behind > 0 else Action.TURN_RIGHT
    other = _OPPOSITE_TURN[turn]
    if abs(math.degrees(behind)) <= REVERSE_CONE_DEG:
        return [Action.BACKWARD, turn, other, Action.FORWARD]
    return [turn, Action.BACKWARD, other, Action.FORWARD]


_OPPOSITE_TURN = {Action.TURN_LEFT: Action.TURN_RIGHT, Action.TURN_RIGHT: Action.TURN_LEFT}


def _same_spot(a: tuple[float, float, float], b: tuple[float, float, float]) -> bool:
    """Two poses within UNDO_SPOT_M and UNDO_SPOT_DEG of each other."""
    turn = abs(math.degrees(math.remainder(a[2] - b[2], 2 * math.pi)))
    return math.hypot(a[0] - b[0], a[1] - b[1]) <= UNDO_SPOT_M and turn <= UNDO_SPOT_DEG
