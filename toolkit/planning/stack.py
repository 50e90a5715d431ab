"""The robot's navigation stack below the local planner: pose + tracking state, nav map, A*, waypoint.

One :class:`NavStack` per PointGoal episode turns each rendered frame into a :class:`Perception` (what
the robot knows: its map-frame pose, the SLAM's tracking state, the ORB features of the frame, the nav
map) and, on request, the local waypoint ``d_s`` ahead on the A* path to the goal. The navigation loop,
the PPO trainer and the recorder all drive the robot through it, so they see the same thing.

Two pose sources (``StackConfig.pose``):

* ``slam`` (default): Nav-SLAM tracks every frame; its pose, its tracking state (LOST = tracking
  failure) and its OctoMap nav map are used. With ``slam.backend: orbslam3`` ORB-SLAM3 tracks instead
  (:class:`toolkit.slam.orbslam3.OrbSlam3Tracker`): its pose and state, and a nav map of its poses.
* ``ground_truth``: for fast ablations. The pose is the simulator's; the nav map integrates every
  ``map_every``-th depth frame at that pose with the same OctoMap projection; tracking failure is a
  **feature-count proxy**: fewer than ``proxy_min_features`` ORB features (the SLAM's extractor) for
  ``proxy_frames`` frames in a row. Every output made this way says so.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np
from pydantic import Field

from toolkit.config import StrictModel
from toolkit.geometry import se2_to_matrix
from toolkit.planning.astar import plan_on_map
from toolkit.planning.local import NavMapView
from toolkit.planning.path import WAYPOINT_DISTANCE, Waypoint, local_waypoint
from toolkit.robot import RobotConfig
from toolkit.se3 import transform
from toolkit.slam.camera import PinholeCamera
from toolkit.slam.config import SlamConfig
from toolkit.slam.features import Features, ORBExtractor
from toolkit.slam.navmap import DepthFrame, NavMap
from toolkit.slam.system import NavSLAM, TrackingState, TrackResult


class StackConfig(StrictModel):
    """Pose source, mapping and global planning of the navigation stack."""

    pose: str = Field(
        "slam",
        pattern="^(slam|ground_truth)$",
        description="slam: pose, tracking failure and nav map from Nav-SLAM; ground_truth: simulator pose, "
        "feature-count proxy for tracking failure (ablations)",
    )
    slam: SlamConfig = SlamConfig()
    waypoint_distance: float = Field(WAYPOINT_DISTANCE, gt=0, description="d_s, m (paper: 0.6)")
    inflation_margin: float = Field(0.05, ge=0, description="A* inflation beyond the robot radius, m")
    unknown_cost: float = Field(2.0, ge=1, description="A* cost of an unknown cell")
    clearance_cost: float = Field(
        0.0,
        ge=0,
        description="A* extra cost of a cell next to the inflation, falling linearly to 0 at clearance_band beyond "
        "it (0: the paper's A*; not in the paper: paths through the middle of free space turn away from walls)",
    )
    clearance_band: float = Field(0.3, gt=0, description="m beyond the inflation over which clearance_cost decays")
    blank_cost: float = Field(
        0.0,
        ge=0,
        description="A* extra cost of a cell within blank_radius of a spot where a forward step blanked the view "
        "(the shield's undo_forward reports them; 0: off, the paper's A*; not in the paper: the next plan looks "
        "for a way that does not face the same blank wall)",
    )
    blank_radius: float = Field(0.3, gt=0, description="m around a blank spot that blank_cost covers")
    blank_ahead: float = Field(
        0.0,
        ge=0,
        description="m ahead of a blank spot, along the heading the robot faced there, where the disc that "
        "blank_cost covers is centred (0: on the spot; ahead: the cells the blank view looked at)",
    )
    map_every: int = Field(4, ge=1, description="ground_truth pose: integrate every n-th depth frame")
    proxy_min_features: int = Field(50, ge=0, description="ground_truth pose: fewer ORB features = a failed frame")
    proxy_frames: int = Field(3, ge=1, description="ground_truth pose: failed frames in a row = tracking failure")
    odometry: bool = Field(
        True,
        description="slam: give Nav-SLAM the commanded motion of the last action as its motion prior (what wheel "
        "odometry gives a robot); false: the constant-velocity model alone, as ORB-SLAM2 in the paper",
    )


@dataclass
class Perception:
    """What the robot knows after one frame, all in the map frame (the start base frame, z up)."""

    pose: tuple[float, float, float]  # x, y, yaw
    state: TrackingState
    features: Features  # the ORB features of this frame (the SLAM's extractor)
    n_inliers: int
    slam: TrackResult | None = None

    @property
    def tracking_failure(self) -> bool:
        return self.state == TrackingState.LOST

    @property
    def n_features(self) -> int:
        return len(self.features)


def camera_motion(T_base_camera: np.ndarray, v: float, omega: float, dt: float) -> np.ndarray:
    """The camera's motion ``T_prev_cur`` when the base drives (v, omega) for ``dt`` s on its arc."""
    dth = omega * dt
    if abs(omega) < 1e-9:
        dx, dy = v * dt, 0.0
    else:
        dx, dy = v / omega * math.sin(dth), v / omega * (1 - math.cos(dth))
    return np.linalg.inv(T_base_camera) @ se2_to_matrix(dx, dy, dth) @ T_base_camera


def _yaw(T: np.ndarray) -> float:
    return math.atan2(T[1, 0], T[0, 0])


class NavStack:
    """Pose, map and waypoints for one PointGoal episode; call :meth:`perceive` once per frame."""

    def __init__(self, cfg: StackConfig, robot: RobotConfig, T_world_map: np.ndarray, goal_map: np.ndarray):
        self.cfg, self.robot = cfg, robot
        self.T_map_world = np.linalg.inv(T_world_map)
        self.goal = np.asarray(goal_map, float)[:2]
        self.T_base_camera = robot.T_base_camera
        self.camera = PinholeCamera.from_config(robot.camera)
        if cfg.pose == "slam":
            if cfg.slam.backend == "orbslam3":
                from toolkit.slam.orbslam3 import OrbSlam3Tracker

                self.slam = OrbSlam3Tracker(self.camera, cfg.slam, T_world_camera0=self.T_base_camera)
            else:
                self.slam = NavSLAM(self.camera, cfg.slam, T_world_camera0=self.T_base_camera)
            self.extractor = self.slam.extractor
            self.navmap = self.slam.navmap
        else:
            self.slam = None
            o = cfg.slam.orb
            self.extractor = ORBExtractor.from_config(o)
            self.navmap = NavMap(cfg.slam.navmap, self.T_base_camera)
        self._frames = 0
        self._failed_run = 0
        self.last: Perception | None = None

    @classmethod
    def for_episode(cls, cfg: StackConfig, robot: RobotConfig, episode) -> NavStack:
        """A stack whose map frame is the episode's start base frame, with the goal given relative to it."""
        T_world_map = se2_to_matrix(*episode.start_position[:2], episode.start_yaw)
        goal = np.linalg.inv(T_world_map) @ np.array([*episode.goal.position[:2], 0.0, 1.0])
        return cls(cfg, robot, T_world_map, goal[:2])

    @property
    def label(self) -> str:
        """How pose and tracking failure were obtained, for every output."""
        if self.slam is None:
            return "ground-truth pose, feature-count tracking proxy"
        return "ORB-SLAM3" if self.cfg.slam.backend == "orbslam3" else "Nav-SLAM"

    def perceive(self, obs: dict, info: dict, t: float, command: tuple[float, float] | None = None) -> Perception:
        """Track (or read) the pose of this frame and update the nav map. ``command``: the (v, omega) the
        robot was commanded since the last frame (the motion prior with ``odometry``)."""
        if self.slam is not None:
            prior = None
            if self.cfg.odometry and command is not None:
                prior = camera_motion(self.T_base_camera, command[0], command[1], self.robot.action_duration)
            r = self.slam.track(obs["rgb"], obs["depth"], t, prior)
            T_map_base = r.T_world_camera @ np.linalg.inv(self.T_base_camera)
            p = Perception((T_map_base[0, 3], T_map_base[1, 3], _yaw(T_map_base)), r.state, r.features, r.n_inliers, r)
        else:
            gray = cv2.cvtColor(obs["rgb"], cv2.COLOR_RGB2GRAY)
            feats = self.extractor.detect(gray, obs["depth"])
            T_map_base = self.T_map_world @ info["T_world_base"]
            T_map_camera = T_map_base @ self.T_base_camera
            if self._frames % self.cfg.map_every == 0:
                cloud = self.camera.depth_cloud(obs["depth"], self.cfg.slam.navmap.pixel_stride)
                self.navmap.insert(DepthFrame(T_map_camera, cloud))
            self._failed_run = self._failed_run + 1 if len(feats) < self.cfg.proxy_min_features else 0
            state = TrackingState.LOST if self._failed_run >= self.cfg.proxy_frames else TrackingState.OK
            pose = (T_map_base[0, 3], T_map_base[1, 3], _yaw(T_map_base))
            p = Perception(pose, state, feats, int((feats.depth > 0).sum()))
        self._frames += 1
        self.last = p
        return p

    def T_map_camera(self, p: Perception) -> np.ndarray:
        """The camera pose (optical frame) in the map frame behind a perception."""
        if p.slam is not None:
            return p.slam.T_world_camera
        x, y, yaw = p.pose
        return se2_to_matrix(x, y, yaw) @ self.T_base_camera

    def landmarks(self, p: Perception) -> np.ndarray:
        """Map-frame points (n, 3) of this frame's keypoints with depth, at its pose: what the tracker matches
        now, so what the next frames can keep in view (the shield's view check, :mod:`toolkit.planning.shield`).
        The local map's points are left out: seen from here many lie behind walls, and the nav map cannot
        tell which (measured on val, session 21)."""
        f = p.features
        ok = f.depth > 0
        return transform(self.T_map_camera(p), self.camera.backproject(f.uv[ok], f.depth[ok]))

    def _blank_costs(self, nav: NavMapView, spots) -> np.ndarray | None:
        if not self.cfg.blank_cost or not len(spots):
            return None
        ahead = self.cfg.blank_ahead
        centres = [(round(x + ahead * math.cos(h), 3), round(y + ahead * math.sin(h), 3)) for x, y, h in spots]
        cost, radius = self.cfg.blank_cost, self.cfg.blank_radius
        return spot_costs(nav.grid.shape, nav.origin, nav.resolution, centres, cost, radius)

    def map_view(self, *points) -> NavMapView | None:
        """The observed part of the nav map around the given points (None before the first keyframe)."""
        if self.navmap is None:
            return None
        return crop_navmap(self.navmap, *points)

    def waypoint(
        self, p: Perception, blank_spots: list[tuple[float, float, float]] = ()
    ) -> tuple[Waypoint, NavMapView | None, np.ndarray | None]:
        """The local waypoint ``d_s`` ahead on the A* path from the robot to the goal, the map view and path;
        ``blank_spots`` ((x, y, heading), map frame) cost ``blank_cost`` more within ``blank_radius`` of the point
        ``blank_ahead`` along the heading."""
        x, y, yaw = p.pose
        nav = self.map_view((x, y), self.goal)
        path = None
        if nav is not None:
            plan = plan_on_map(
                nav.grid,
                nav.origin,
                nav.resolution,
                (x, y),
                self.goal,
                self.robot.radius + self.cfg.inflation_margin,
                self.cfg.unknown_cost,
                clearance=nav.clearance,  # one distance transform per step, shared with DWA
                clearance_cost=self.cfg.clearance_cost,
                clearance_band=self.cfg.clearance_band,
                extra_cost=self._blank_costs(nav, blank_spots),
            )
            path = plan.path
        return local_waypoint(path, x, y, yaw, self.goal, self.cfg.waypoint_distance), nav, path


def spot_costs(
    shape: tuple[int, int], origin: tuple[float, float], resolution: float, spots, cost: float, radius: float
) -> np.ndarray:
    """``cost`` on every cell whose centre lies within ``radius`` of one of ``spots`` (world x, y), else 0."""
    ys = origin[1] + (np.arange(shape[0]) + 0.5) * resolution
    xs = origin[0] + (np.arange(shape[1]) + 0.5) * resolution
    out = np.zeros(shape)
    for sx, sy in set(spots):  # a robot rocking at one blank wall reports the same spot many times
        near = (ys[:, None] - sy) ** 2 + (xs[None, :] - sx) ** 2 <= radius**2
        out[near] = cost
    return out


def crop_navmap(navmap: NavMap, *points, pad_m: float = 1.5) -> NavMapView:
    """The part of the (40 m) nav map that holds the observed cells and the given points, plus a pad:
    distance transforms and A* then work on a few hundred cells a side instead of 800."""
    grid, res, (ox, oy) = navmap.grid, navmap.cfg.resolution, navmap.origin
    rows, cols = np.nonzero(grid != -1)
    pts = np.array(points, float)
    pr, pc = ((pts[:, 1] - oy) / res).astype(int), ((pts[:, 0] - ox) / res).astype(int)
    pad = int(pad_m / res)
    r0 = max(min(rows.min(initial=pr.min()), pr.min()) - pad, 0)
    r1 = min(max(rows.max(initial=pr.max()), pr.max()) + pad + 1, grid.shape[0])
    c0 = max(min(cols.min(initial=pc.min()), pc.min()) - pad, 0)
    c1 = min(max(cols.max(initial=pc.max()), pc.max()) + pad + 1, grid.shape[1])
    return NavMapView(grid[r0:r1, c0:c1], (ox + c0 * res, oy + r0 * res), res)
