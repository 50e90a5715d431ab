"""Expert labels for every frame a driver visits (``labels: expert`` in ``safenav record``).

Per frame: each mode expert's action at the frame's ground-truth pose (normal: along the ground-truth
shortest path to the *held* waypoint, the one the learner's normal mode sees; collision and tracking
avoidance: with progress measured on the feature-aware field to the goal), the mode the paper's
switching picks from the frame's d_min and N_track (with its 2-step persistence over the recorded
frames), and the trackability map's prediction for the view. Labels depend only on the state, never on
which driver produced it, so a learner's own trajectories can be labelled (DAgger).
"""

from __future__ import annotations

import math

import numpy as np

from toolkit.experts.field import CostField, FieldConfig
from toolkit.experts.modes import ModeExperts
from toolkit.experts.safe import SafeExpertConfig, load_scene_trackability, scene_views
from toolkit.geometry import se2_to_matrix
from toolkit.planning.local import LocalPlanner, LocalPlannerInput
from toolkit.planning.loop import StepRecord
from toolkit.planning.trackability import ViewProbe
from toolkit.rl.modes import Mode, ModeSwitch
from toolkit.rl.rewards import depth_stats
from toolkit.robot import Action
from toolkit.scenes.occupancy import OccupancyGrid
from toolkit.sim.kinematics import Pose2D
from toolkit.slam.config import ORBConfig

LABEL_MODES = (Mode.NORMAL, Mode.COLLISION_AVOIDANCE, Mode.TRACKING_FAILURE_AVOIDANCE)
WINDOW_M = 1.5  # half-side of the map window for the path to the held waypoint (0.6 m away)


def crop_grid(grid: OccupancyGrid, x: float, y: float, half: float) -> OccupancyGrid:
    """The part of a ground-truth grid within ``half`` metres of (x, y)."""
    r, c = grid.world_to_cell(x, y)
    n = int(math.ceil(half / grid.resolution))
    r0, c0 = max(r - n, 0), max(c - n, 0)
    r1, c1 = min(r + n + 1, grid.shape[0]), min(c + n + 1, grid.shape[1])
    origin = (grid.origin[0] + c0 * grid.resolution, grid.origin[1] + r0 * grid.resolution)
    return OccupancyGrid(grid.clearance[r0:r1, c0:c1], grid.resolution, origin)


class WaypointFields:
    """The cost field to a held waypoint on a ground-truth grid window around the robot (``WINDOW_M``), made
    once per waypoint: the normal expert's path to the waypoint the learner's normal mode sees."""

    def __init__(self, grid: OccupancyGrid, radius: float):
        self.grid, self.radius = grid, radius
        self._key: tuple[float, float] | None = None
        self._field: CostField | None = None

    def to(self, target_xy, x: float, y: float) -> CostField:
        """The field to ``target_xy`` (world frame), for a robot at (x, y)."""
        key = (round(float(target_xy[0]), 3), round(float(target_xy[1]), 3))
        if key != self._key:
            window = crop_grid(self.grid, x, y, WINDOW_M)
            self._field = CostField(window, self.radius, key, None, FieldConfig(weight=0))
            self._key = key
        return self._field


class ExpertLabeler:
    """Labels the frames of the episodes run in one env (call :meth:`start` after each reset)."""

    def __init__(self, env, dataset_dir, cfg: SafeExpertConfig | None = None):
        self.env, self.dataset_dir = env, dataset_dir
        self.cfg = cfg or SafeExpertConfig()
        self._tmaps: dict = {}
        self.switch = ModeSwitch(self.cfg.switch, LABEL_MODES)

    def start(self) -> None:
        base = self.env.unwrapped
        spec, robot = base.scene_spec, base.cfg.robot
        if spec.scene_id not in self._tmaps:
            self._tmaps[spec.scene_id] = load_scene_trackability(self.dataset_dir, spec, robot)
        self.tmap = self._tmaps[spec.scene_id]
        views = None
        if self.cfg.experts.views == "rendered":
            views = scene_views(spec.scene_id, self.tmap, base.gt_map, self.cfg.lattice.heading_bins)
            views.render_fn = ViewProbe(None, robot, ORBConfig(), env=self.env).rendered_view
        self.experts = ModeExperts(base.gt_map, base.collision_world, robot, self.tmap, self.cfg.experts, views)
        ep = base.episode
        self.goal_field = CostField(base.gt_map, robot.radius, ep.goal.position[:2], self.tmap, self.cfg.path)
        self.T_world_map = se2_to_matrix(*ep.start_position[:2], ep.start_yaw)
        self.switch.reset()
        self.waypoint_fields = WaypointFields(base.gt_map, robot.radius)

    def _waypoint_field(self, wp_map_xy, pose: Pose2D) -> CostField:
        wx, wy, _, _ = self.T_world_map @ np.array([wp_map_xy[0], wp_map_xy[1], 0.0, 1.0])
        return self.waypoint_fields.to((wx, wy), pose.x, pose.y)

    def __call__(self, rec: StepRecord) -> dict:
        """The label columns of one frame (see :data:`toolkit.record.frames.LABEL_COLUMNS`)."""
        T = np.asarray(rec.info["T_world_base"], float).reshape(4, 4)
        pose = Pose2D(float(T[0, 3]), float(T[1, 3]), math.atan2(T[1, 0], T[0, 0]))
        return self.label(pose, rec.obs["depth"], rec.perception.n_features, rec.waypoint)

    def label(self, pose: Pose2D, depth: np.ndarray, n_features: int, wp) -> dict:
        """The label columns at a ground-truth pose, given the frame's depth, feature count and held
        waypoint (map frame; None on the last frame). Call once per frame, in order (the switching's
        persistence)."""
        d_min, _ = depth_stats(depth, self.cfg.far)
        is_goal = wp.is_goal if wp is not None else True
        mode = self.switch.update(d_min, n_features, is_goal)
        normal_field = self._waypoint_field(wp.xy, pose) if wp is not None else self.goal_field
        # with experts.views: rendered, only the picked mode's label renders views: a mode learns from (and
        # the label driver executes) the frames where the switching picks it, and renders cost ~45 ms each
        return {
            "expert_mode": mode.value,
            "expert_normal": int(self.experts.normal(pose, normal_field, mode == Mode.NORMAL)),
            "expert_collision_avoidance": int(
                self.experts.collision_avoidance(pose, self.goal_field, check_views=mode == Mode.COLLISION_AVOIDANCE)
            ),
            "expert_tracking_failure_avoidance": int(
                self.experts.tracking_failure_avoidance(pose, self.goal_field, mode == Mode.TRACKING_FAILURE_AVOIDANCE)
            ),
            "trackability_predicted": float(self.tmap.at(pose.x, pose.y, pose.yaw)),
        }


class LabelDriver(LocalPlanner):
    """``planner: labels``: drives by the expert labels themselves, the action of the mode the paper's
    switching picks at each frame, with the learned policies' waypoint holding (k steps or D_wp).

    The driver the learned modes imitate exactly: its frames have the inputs a Safe-Nav policy sees (a
    waypoint held for up to k = 15 steps, so o_dis runs from 0.6 m down to D_wp) and its actions are the
    labels, so behaviour cloning on its recordings has no driver / label mismatch. The Safe expert
    (``planner: expert``) plans view-aware routes of its own and replans every step; its frames are
    labelled the same way but visit states a waypoint-following learner does not."""

    def __init__(self, env, dataset_dir, cfg: SafeExpertConfig | None = None, hold: int = 15, radius: float = 0.2):
        self.env = env
        self.labeler = ExpertLabeler(env, dataset_dir, cfg)
        self.waypoint_hold, self.waypoint_radius = hold, radius
        self._started = False
        self.last_mode: str = ""
        self.last_labels: dict | None = None  # the labels of the frame just acted on (taken by DriverLabels)
        self._mode_steps: dict[str, int] = {}

    def reset(self) -> None:
        self._started = False
        self.last_mode = ""
        self.last_labels = None
        self._mode_steps = {m.value: 0 for m in LABEL_MODES}

    def start(self) -> None:
        """Start labelling the episode the env has just been reset to (once per episode)."""
        if not self._started:
            self.labeler.start()
            self._started = True

    def act(self, inp: LocalPlannerInput) -> Action:
        self.start()  # the loop resets the env before the planner: the episode is known now
        p = self.env.unwrapped.pose
        labels = self.labeler.label(Pose2D(p.x, p.y, p.yaw), inp.obs["depth"], inp.perception.n_features, inp.waypoint)
        self.last_labels = labels
        self.last_mode = labels["expert_mode"]
        self._mode_steps[self.last_mode] += 1
        return Action(labels[f"expert_{self.last_mode}"])

    def step_info(self) -> dict:
        return {"mode": self.last_mode}

    def stats(self) -> dict:
        return {"mode_steps": dict(self._mode_steps)}


class DriverLabels:
    """The label columns of a recording whose driver is a :class:`LabelDriver` (``planner: labels`` with
    ``labels: expert``): the labels the driver computed to act on a frame, instead of computing them a
    second time (with rendered views each costs renders). The last frame, which no action follows, is
    labelled by the driver's labeler, whose switching has seen every frame before it."""

    def __init__(self, driver: LabelDriver):
        self.driver = driver

    def start(self) -> None:
        self.driver.start()

    def __call__(self, rec: StepRecord) -> dict:
        labels, self.driver.last_labels = self.driver.last_labels, None
        if rec.action is None or labels is None:
            return self.driver.labeler(rec)
        return labels
