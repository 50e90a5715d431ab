"""The three mode experts: for any ground-truth pose, the action each movement mode should take.

* **normal**: follow the ground-truth path (the feature-aware cost field) to a target, steering like
  the oracle (turn towards the point ``lookahead`` along the path, forward when roughly facing it).
* **collision avoidance**: among the collision-free forward / left / right, the one that leaves the most
  free space ahead and around the body, with progress towards the target as a smaller term.
* **tracking-failure avoidance**: among the collision-free forward / left / right / backward, the one
  whose next views (the action repeated up to ``horizon`` steps) the trackability map predicts the most
  ORB features for, with progress as a tie-break.

Each returns an action for any state (it never fails: with no free action it returns the first
preference), so it can label the states a learner visits.
"""

from __future__ import annotations

import math

import numpy as np
from pydantic import Field

from toolkit.config import StrictModel
from toolkit.experts.field import CostField
from toolkit.experts.lattice import ViewCounts
from toolkit.planning.oracle import steer_order
from toolkit.planning.path import point_along
from toolkit.robot import Action, RobotConfig
from toolkit.scenes.occupancy import OccupancyGrid
from toolkit.scenes.trackability import TrackabilityMap
from toolkit.sim.kinematics import CollisionWorld, Pose2D

TURNS = (Action.FORWARD, Action.TURN_LEFT, Action.TURN_RIGHT)


class ExpertConfig(StrictModel):
    """Tuning of the mode experts."""

    lookahead: float = Field(0.3, gt=0, description="normal: steer towards the path point this far ahead, m")
    normal: str = Field(
        "steer",
        pattern="^(steer|search)$",
        description="normal: steer: the oracle's steering order towards the lookahead point; search: the first "
        "action of the best collision-free sequence of search_depth steps (forward / left / right), scored by "
        "the steps still to go from its end (path cost and the turn to face the path) and a penalty where "
        "the camera there sees an obstacle nearer than near_depth (the turning radius and collision "
        "avoidance's trigger, which the steering order cannot see)",
    )
    search_depth: int = Field(3, ge=1, le=5, description="normal search: sequence length, steps")
    near_depth: float = Field(
        0.35,
        ge=0,
        description="normal search: an obstacle in the camera's field of view nearer than this (depth along "
        "the optical axis, m; Th_depth = 0.3 triggers collision avoidance) makes a sequence's end near",
    )
    near_penalty: float = Field(3.0, ge=0, description="normal search: steps an end near an obstacle costs")
    ahead_max: float = Field(1.0, gt=0, description="collision avoidance: free space ahead counted up to, m")
    progress_weight: float = Field(2.0, ge=0, description="collision avoidance: weight of progress per metre")
    horizon: int = Field(3, ge=1, le=10, description="tracking avoidance: steps each action is looked ahead")
    discount: float = Field(0.9, gt=0, le=1, description="tracking avoidance: weight of a view k steps ahead")
    backward_penalty: float = Field(30.0, ge=0, description="tracking avoidance: features a backward step costs")
    views: str = Field(
        "map",
        pattern="^(map|rendered)$",
        description="map: judge views by the trackability map; rendered: render the views an action leads to "
        "(normal: skip a step into a blind view or one that swaps the picture; tracking avoidance: count "
        "rendered features), as the Safe expert's planner does",
    )
    blind: int = Field(150, ge=0, description="rendered views: fewer ORB features with depth than this is blind")
    lose_track_penalty: float = Field(
        2.0,
        ge=0,
        description="rendered views, collision avoidance: score (about metres of free space) a first step that "
        "loses the track costs",
    )
    min_carried: int = Field(
        100, ge=0, description="rendered views: a step must keep this many of the current view's features"
    )


class ModeExperts:
    """The mode experts of one scene (ground-truth map, obstacles and trackability map)."""

    def __init__(
        self,
        grid: OccupancyGrid,
        collision: CollisionWorld,
        robot: RobotConfig,
        tmap: TrackabilityMap | None,
        cfg: ExpertConfig | None = None,
        views: ViewCounts | None = None,
    ):
        """``views`` (rendered view counts of the scene) is what ``cfg.views: rendered`` judges views by."""
        self.grid, self.collision, self.robot, self.tmap = grid, collision, robot, tmap
        self.cfg = cfg or ExpertConfig()
        if self.cfg.views == "rendered" and views is None:
            raise ValueError("views: rendered needs the scene's rendered view counts (ViewCounts with a renderer)")
        self.views = views if self.cfg.views == "rendered" else None

    # ---- kinematics --------------------------------------------------------------------------------
    def step(self, pose: Pose2D, action: Action) -> tuple[Pose2D, bool]:
        """The pose after ``action`` and whether it collides."""
        v, w = self.robot.velocities(action)
        new, hit, _ = self.collision.move(pose, v, w, self.robot.action_duration, self.robot.radius)
        return new, hit

    def free_ahead(self, pose: Pose2D) -> float:
        """How far the body could drive straight ahead before touching an obstacle, m (up to ahead_max)."""
        s = np.arange(0.0, self.cfg.ahead_max + 1e-9, 0.05)
        pts = np.stack([pose.x + s * math.cos(pose.yaw), pose.y + s * math.sin(pose.yaw)], 1)
        blocked = self.collision.clearance(pts) < self.robot.radius
        return float(s[int(np.argmax(blocked))]) if blocked.any() else self.cfg.ahead_max

    def _first_free(self, pose: Pose2D, order) -> Action:
        for a in order:
            if not self.step(pose, a)[1]:
                return a
        return order[0]

    # ---- the experts -------------------------------------------------------------------------------
    def swaps_view(self, pose: Pose2D, nxt: Pose2D) -> bool:
        """Rendered views: whether a step from a view that is not blind keeps fewer than ``min_carried`` of
        its features in view (a turn past a near door jamb swaps the whole picture with 1000 in view)."""
        v, blind = self.views, self.cfg.blind
        if v.render(pose.x, pose.y, pose.yaw) < blind or v.render(nxt.x, nxt.y, nxt.yaw) < blind:
            return False
        carried = v.carried(pose, nxt)
        return carried is not None and carried < self.cfg.min_carried

    def keeps_track(self, pose: Pose2D, nxt: Pose2D) -> bool:
        """Rendered views: whether a step from ``pose`` to ``nxt`` arrives at a view that is not blind and
        does not swap the picture."""
        return self.views.render(nxt.x, nxt.y, nxt.yaw) >= self.cfg.blind and not self.swaps_view(pose, nxt)

    def normal(self, pose: Pose2D, field: CostField, check_views: bool = True) -> Action:
        """Follow ``field``'s path towards its target; with rendered views (and ``check_views``), the first
        free action in the preference order (``cfg.normal``) that keeps the track, where one does."""
        target = point_along(field.path(pose.x, pose.y), self.cfg.lookahead)
        order = steer_order(pose.x, pose.y, pose.yaw, target, self.robot.omega_deg)
        if self.cfg.normal == "search":
            order = self.search_order(pose, field) or order
        if self.views is not None and check_views:
            for a in order:
                if a == Action.BACKWARD:
                    break  # not a normal-mode action: fall back to the plain order
                nxt, hit = self.step(pose, a)
                if not hit and self.keeps_track(pose, nxt):
                    return a
        return self._first_free(pose, order)

    def steps_to_go(self, pose: Pose2D, field: CostField) -> float:
        """About how many steps from ``pose`` to the field's target: its path cost at full speed plus the
        turns to face the path's lookahead point, and ``near_penalty`` where the camera there sees an obstacle
        nearer than ``near_depth``."""
        cost = field.cost(pose.x, pose.y)
        if not math.isfinite(cost):
            return math.inf
        target = point_along(field.path(pose.x, pose.y), self.cfg.lookahead)
        angle = math.atan2(target[1] - pose.y, target[0] - pose.x) - pose.yaw
        turn = abs((angle + math.pi) % (2 * math.pi) - math.pi)
        step_m = self.robot.v_max * self.robot.action_duration
        near = self.sees_near(pose, self.cfg.near_depth)
        return cost / step_m + turn / math.radians(self.robot.omega_deg) + self.cfg.near_penalty * near

    def sees_near(self, pose: Pose2D, depth: float, rays: int = 7) -> bool:
        """Whether the camera at ``pose`` sees an obstacle footprint nearer than ``depth`` (along its optical
        axis, as the depth image's d_min measures), on ``rays`` rays across its horizontal field of view."""
        cam = self.robot.camera
        cx = pose.x + cam.mount_forward * math.cos(pose.yaw)
        cy = pose.y + cam.mount_forward * math.sin(pose.yaw)
        half = math.radians(cam.hfov_deg) / 2
        theta = np.linspace(-half, half, rays)
        t = self.collision.ray_entries(cx, cy, pose.yaw + theta)  # exact entries, (rays, boxes)
        # within 1 cm of a footprint counts, as the 2 cm ray marching this replaces did
        return bool((t.min(axis=1, initial=np.inf) * np.cos(theta) < depth + 0.01).any())

    def search_order(self, pose: Pose2D, field: CostField) -> list[Action]:
        """Forward / left / right ordered by the best collision-free sequence of ``search_depth`` steps each
        starts (its length + :meth:`steps_to_go` from its end; an action whose first step collides is
        left out, and a pose from which every step collides ends its sequence there, with the near
        penalty). Empty where every first step collides or no end is on the field's map."""

        def best(p: Pose2D, depth: int) -> float:
            if depth == 0:
                return self.steps_to_go(p, field)
            scores = []
            for a in TURNS:
                nxt, hit = self.step(p, a)
                scores.append(1 + best(nxt, depth - 1) if not hit else math.inf)
            return min(scores) if math.isfinite(min(scores)) else self.steps_to_go(p, field) + self.cfg.near_penalty

        scored = []
        for a in TURNS:
            nxt, hit = self.step(pose, a)
            if not hit:
                scored.append((1 + best(nxt, self.cfg.search_depth - 1), TURNS.index(a), a))
        if not any(math.isfinite(score) for score, _, _ in scored):
            return []  # off the field's map: no basis for a choice
        return [a for _, _, a in sorted(scored)]

    def rollout(self, pose: Pose2D, action: Action, steps: int | None = None) -> list[Pose2D]:
        """The poses of ``action`` repeated ``steps`` (default ``horizon``) times, until the first that would
        collide."""
        out, p = [], pose
        for _ in range(steps or self.cfg.horizon):
            p, hit = self.step(p, action)
            if hit:
                break
            out.append(p)
        return out

    def _progress(self, pose: Pose2D, nxt: Pose2D, field: CostField | None) -> float:
        if field is None:
            return 0.0
        gain = field.cost(pose.x, pose.y) - field.cost(nxt.x, nxt.y)
        return gain if math.isfinite(gain) else -1.0

    def collision_avoidance(
        self, pose: Pose2D, field: CostField | None = None, prefer: Action | None = None, check_views: bool = True
    ) -> Action:
        """Restore clearance (free space ahead + around the body, ``horizon`` steps on) while keeping progress;
        ``prefer`` (the last turn taken) gets a small bonus so that the robot does not dither left and right.
        With rendered views (and ``check_views``), a first step that loses the track (a blind or swapped
        view) costs ``lose_track_penalty``: near a wall the freest way is often to face a blank one."""
        check = self.views is not None and check_views
        best, best_score = None, -math.inf
        for a in TURNS:
            poses = self.rollout(pose, a)
            if not poses:
                continue  # the first step collides
            end = poses[-1]
            around = float(self.collision.clearance(np.array([[end.x, end.y]]))[0]) - self.robot.radius
            score = self.free_ahead(end) + 0.5 * min(around, 0.3) + len(poses) / self.cfg.horizon
            score += self.cfg.progress_weight * self._progress(pose, poses[0], field)
            score += 0.1 if a == prefer and a != Action.FORWARD else 0.0
            if check and not self.keeps_track(pose, poses[0]):
                score -= self.cfg.lose_track_penalty
            if score > best_score:
                best, best_score = a, score
        return best if best is not None else self._first_free(pose, (*TURNS, Action.BACKWARD))

    def tracking_failure_avoidance(
        self, pose: Pose2D, field: CostField | None = None, check_views: bool = True
    ) -> Action:
        """Keep or restore a trackable view (predicted by the trackability map or, with rendered views and
        ``check_views``, counted in renders; a first step that swaps the picture then counts as blind)."""
        if self.tmap is None:
            raise ValueError("the tracking-failure-avoidance expert needs the scene's trackability map")
        rendered = self.views is not None and check_views
        count = self.views.render if rendered else lambda x, y, yaw: float(self.tmap.at(x, y, yaw))
        best, best_score = None, -math.inf
        for a in (*TURNS, Action.BACKWARD):
            poses = self.rollout(pose, a)
            if not poses:
                continue  # the first step collides
            value = max(self.cfg.discount**h * count(p.x, p.y, p.yaw) for h, p in enumerate(poses))
            if rendered and self.swaps_view(pose, poses[0]):
                value = min(value, 0.0)
            if a == Action.BACKWARD:
                value -= self.cfg.backward_penalty
            value += 50.0 * self._progress(pose, poses[0], field)  # a tie-break: 0.1 m of progress = 5 features
            if value > best_score:
                best, best_score = a, value
        return best if best is not None else self._first_free(pose, (*TURNS, Action.BACKWARD))
