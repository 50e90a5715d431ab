"""``SafeNav-PointNav-v1``: a ManiSkill3 PointGoal navigation task in a generated apartment.

The robot is a kinematic disc carrying an RGB-D camera at 0.45 m, 0.15 m ahead of its centre at the
front of the body (640x480, 57 deg horizontal FOV, depth 0.1-10 m: the paper's "Simulation setup").
Each step executes one action for 0.5 s:

* ``action_mode="discrete"``: ``Action.FORWARD`` (v_max, 0), ``TURN_LEFT`` (v_min, +omega),
  ``TURN_RIGHT`` (v_min, -omega), ``BACKWARD`` (-v_max, 0) -- the paper's "Action space";
* ``action_mode="velocity"``: a continuous ``(v, omega)`` in m/s and rad/s (for DWA).

**Randomised**: nothing by the env itself when episodes are given (they fix start and goal); without
episodes, a start and goal are drawn with the habitat rules from the episode seed.
**Success**: the base within the goal radius (0.2 m) of the goal; there is no STOP action.
**Failure**: a collision (the footprint touches an obstacle; the robot stops at the last free pose).

Observations (``obs_mode="rgbd"``): ``rgb`` uint8 HxWx3, ``depth`` float32 HxW metres (0 = nothing within
``far``; a surface nearer than ``near`` reads ``near``),
``pointgoal`` float32 [distance, angle] of the goal in the robot frame (eq. 5-6, angle left-positive).
``info`` carries the ground truth: ``T_world_base``, ``T_world_camera`` (optical frame, x right,
y down, z forward), ``collision``, ``distance_to_goal``, ``geodesic_to_goal``, ``path_length``.
"""

from __future__ import annotations

import math
from functools import cached_property
from pathlib import Path
from typing import Any

import cv2
import gymnasium as gym
import numpy as np
import torch
from mani_skill.envs.sapien_env import BaseEnv
from mani_skill.render.shaders import ShaderConfig
from mani_skill.sensors.camera import CameraConfig as MSCameraConfig
from mani_skill.utils.registration import register_env
from mani_skill.utils.structs.pose import Pose
from pydantic import Field

from toolkit.config import StrictModel
from toolkit.episodes.episode import PointNavEpisode
from toolkit.episodes.geodesic import GridGraph
from toolkit.episodes.sampler import EpisodeSamplerConfig, sample_episodes
from toolkit.errors import ConfigError
from toolkit.geometry import relative_distance_angle, se2_to_matrix, yaw_to_quat_wxyz
from toolkit.robot import RobotConfig
from toolkit.scenes.occupancy import OccupancyGrid, compute_occupancy
from toolkit.scenes.spec import SceneSpec
from toolkit.sim.builder import add_lights, build_scene
from toolkit.sim.kinematics import CollisionWorld, Pose2D
from toolkit.sim.vulkan import ensure_rendering_device

ENV_ID = "SafeNav-PointNav-v1"
CAMERA_UID = "rgbd"


class EnvConfig(StrictModel):
    """How the environment simulates and renders."""

    robot: RobotConfig = RobotConfig()
    action_mode: str = Field("discrete", pattern="^(discrete|velocity)$")
    max_episode_steps: int = Field(500, ge=1, le=100000, description="step limit of a PointGoal episode")
    sim_backend: str = Field("physx_cpu", description="ManiSkill sim backend: physx_cpu | physx_cuda")
    render_backend: str = Field("cpu", description="ManiSkill render backend: cpu (sapien_cpu) | gpu")
    shader: str = Field("minimal", description="ManiSkill shader pack: minimal (fast) | default")
    reward_mode: str = Field("dense", pattern="^(dense|sparse|none)$")
    success_reward: float = Field(2.5, description="habitat PointNav success bonus (dense/sparse modes)")
    slack_reward: float = Field(-0.01, description="habitat PointNav per-step penalty (dense mode)")
    collision_reward: float = Field(-1.0, description="penalty for ending the episode in a collision")


# The renderer's near clipping plane, m. The camera sits inside the body, ``radius - mount_forward`` (3 cm)
# behind its front: with the clipping plane at the sensor's 0.1 m range, a wall closer than that vanished
# from the RGB and the depth, and the robot saw the room behind it in the step before it hit the wall.
# Surfaces nearer than the sensor's ``near`` now render and read ``near`` in depth (habitat-lab's depth
# sensor clips to min_depth the same way), so d_min and the switching see them.
RENDER_NEAR_PLANE = 0.01


def saturate_near(depth, near: float):
    """Depth (numpy or torch, metres, 0 = nothing within far) with readings in (0, near) set to ``near``."""
    if isinstance(depth, torch.Tensor):
        return torch.where((depth > 0) & (depth < near), torch.full_like(depth, near), depth)
    depth[(depth > 0) & (depth < near)] = near
    return depth


def _depth_shader(pack: str) -> ShaderConfig:
    """RGB uint8 and depth as float32 metres (0 where nothing is within [near, far])."""
    if pack == "minimal":
        return ShaderConfig(
            shader_pack="minimal",
            texture_names={"Color": ["rgb"], "PositionSegmentation": ["depth"]},
            texture_transforms={
                "Color": lambda data: {"rgb": data[..., :3]},
                # minimal packs camera-frame position in millimetres (OpenGL frame: depth = -z)
                "PositionSegmentation": lambda data: {"depth": -data[..., 2].to(torch.float32) / 1000.0},
            },
        )
    if pack == "default":
        return ShaderConfig(
            shader_pack="default",
            texture_names={"Color": ["rgb"], "Position": ["depth"]},
            texture_transforms={
                "Color": lambda data: {"rgb": (data[..., :3] * 255).clamp(0, 255).to(torch.uint8)},
                "Position": lambda data: {"depth": -data[..., 2]},
            },
        )
    raise ConfigError(f"shader '{pack}' is not supported; use 'minimal' or 'default'")


@register_env(ENV_ID, max_episode_steps=500)
class PointNavEnv(BaseEnv):
    """PointGoal navigation in a SceneSpec apartment (see the module docstring)."""

    SUPPORTED_OBS_MODES = ("rgbd", "none")
    SUPPORTED_REWARD_MODES = ("dense", "sparse", "none")

    def __init__(
        self,
        *args,
        scene: SceneSpec | str | Path,
        episodes: list[PointNavEpisode] | None = None,
        config: EnvConfig | dict | None = None,
        **kwargs,
    ):
        self.cfg = config if isinstance(config, EnvConfig) else EnvConfig.model_validate(config or {})
        if kwargs.get("render_backend", self.cfg.render_backend) != "gpu":
            ensure_rendering_device()
        kwargs.setdefault("sim_backend", self.cfg.sim_backend)
        kwargs.setdefault("render_backend", self.cfg.render_backend)
        kwargs.setdefault("reward_mode", self.cfg.reward_mode)
        self._load_spec(scene)
        self.episodes = list(episodes or [])
        self.episode: PointNavEpisode | None = None
        self.pose = Pose2D(0.0, 0.0, 0.0)
        self.collided = False
        self.path_length = 0.0
        self._goal_distance = None
        super().__init__(*args, robot_uids="none", **kwargs)
        if self.cfg.action_mode == "discrete":
            self.single_action_space = gym.spaces.Discrete(4)
        else:
            r = self.cfg.robot
            hi = np.array([r.v_max, max(r.omega, 1e-3)], np.float32)
            self.single_action_space = gym.spaces.Box(-hi, hi, dtype=np.float32)
        self.action_space = self.single_action_space
        self._orig_single_action_space = self.single_action_space

    @cached_property
    def single_observation_space(self) -> gym.spaces.Dict:
        """Bounded spaces of one observation (ManiSkill derives unbounded ones from a sample): pointgoal
        distance up to the scene's diagonal and angle in [-pi, pi]; RGB 0-255; depth 0 (nothing within
        ``far``) to ``far`` m."""
        diagonal = math.hypot(*self.gt_map.shape) * self.gt_map.resolution
        spaces = {
            "pointgoal": gym.spaces.Box(
                np.array([0.0, -math.pi], np.float32), np.array([diagonal, math.pi], np.float32), dtype=np.float32
            )
        }
        if self._obs_mode == "rgbd":
            cam = self.cfg.robot.camera
            spaces["rgb"] = gym.spaces.Box(0, 255, (cam.height, cam.width, 3), np.uint8)
            spaces["depth"] = gym.spaces.Box(0.0, cam.far, (cam.height, cam.width), np.float32)
        return gym.spaces.Dict(spaces)

    # ---- scene -----------------------------------------------------------------------------------
    def _load_spec(self, scene: SceneSpec | str | Path) -> None:
        self.scene_spec = scene if isinstance(scene, SceneSpec) else SceneSpec.load(scene)
        r = self.cfg.robot
        self.collision_world = CollisionWorld(self.scene_spec, r.height)
        self.gt_map: OccupancyGrid = compute_occupancy(self.scene_spec, r.height)
        self._graph = GridGraph.from_mask(self.gt_map.navigable(r.radius))

    @property
    def _default_sensor_configs(self):
        cam = self.cfg.robot.camera
        return [
            MSCameraConfig(
                CAMERA_UID,
                Pose.create_from_pq([cam.mount_forward, 0.0, cam.mount_height], [1.0, 0.0, 0.0, 0.0]),
                cam.width,
                cam.height,
                intrinsic=cam.intrinsic,
                near=min(RENDER_NEAR_PLANE, cam.near),
                far=cam.far,
                mount=self.robot_body,
                shader_config=_depth_shader(self.cfg.shader),
            )
        ]

    @property
    def _default_human_render_camera_configs(self):
        return []

    def _load_scene(self, options: dict):
        build_scene(self.scene, self.scene_spec)
        builder = self.scene.create_actor_builder()
        builder.initial_pose = Pose.create_from_pq([0.0, 0.0, 0.0]).sp
        self.robot_body = builder.build_kinematic(name="robot")

    def _load_lighting(self, options: dict):
        add_lights(self.scene, self.scene_spec)

    # ---- ManiSkill hooks for a robot-less task -----------------------------------------------------
    def _get_obs_agent(self):
        return dict()

    def get_state_dict(self):
        return self.scene.get_sim_state()

    # ---- episodes --------------------------------------------------------------------------------
    def reset(self, seed=None, options=None):
        """Options: ``scene`` (SceneSpec or path: rebuilds the scene), ``episode`` (a PointNavEpisode) or
        ``episode_index`` (into the episodes given at construction)."""
        options = dict(options or {})
        if "scene" in options:
            self._load_spec(options.pop("scene"))
            options["reconfigure"] = True
        return super().reset(seed=seed, options=options)

    def _pick_episode(self, options: dict) -> PointNavEpisode:
        if "episode" in options:
            return options["episode"]
        if "episode_index" in options:
            return self.episodes[int(options["episode_index"])]
        if self.episodes:
            return self.episodes[int(self._episode_rng.randint(len(self.episodes)))]
        return sample_episodes(
            self.gt_map,
            self.scene_spec.scene_id,
            1,
            EpisodeSamplerConfig(),
            self.cfg.robot.radius,
            seed=int(self._episode_seed[0]),
            id_prefix="random-",
        )[0]

    def _initialize_episode(self, env_idx: torch.Tensor, options: dict):
        ep = self._pick_episode(options)
        if ep.scene_id != self.scene_spec.scene_id:
            raise ConfigError(
                f"episode {ep.episode_id} is for scene '{ep.scene_id}' but the env holds "
                f"'{self.scene_spec.scene_id}'; pass options={{'scene': ...}} to switch scenes"
            )
        self.episode = ep
        self.pose = Pose2D(ep.start_position[0], ep.start_position[1], ep.start_yaw)
        self.collided = False
        self.path_length = 0.0
        goal_cell = self.gt_map.world_to_cell(*ep.goal.position[:2])
        dist, _ = self._graph.distances_from(goal_cell)
        self._goal_distance = dist * self.gt_map.resolution
        self._prev_geodesic = self.geodesic_to_goal()
        self._place_robot()

    def _place_robot(self) -> None:
        p = self.pose
        self.robot_body.set_pose(Pose.create_from_pq([p.x, p.y, 0.0], yaw_to_quat_wxyz(p.yaw)))

    # ---- stepping --------------------------------------------------------------------------------
    def velocities(self, action: Any) -> tuple[float, float]:
        """(v, omega) of an action in the env's action mode."""
        a = np.asarray(action.cpu() if isinstance(action, torch.Tensor) else action).reshape(-1)
        if self.cfg.action_mode == "discrete":
            if a.size != 1 or not 0 <= int(a[0]) < 4:
                raise ValueError(
                    f"discrete action must be 0-3 (FORWARD, TURN_LEFT, TURN_RIGHT, BACKWARD), got {action}"
                )
            return self.cfg.robot.velocities(int(a[0]))
        if a.size != 2:
            raise ValueError(f"velocity action must be (v, omega), got {action}")
        lo, hi = self.single_action_space.low, self.single_action_space.high
        v, w = np.clip(a.astype(float), lo, hi)
        return float(v), float(w)

    def _step_action(self, action):
        v, w = self.velocities(action)
        r = self.cfg.robot
        self.pose, self.collided, travelled = self.collision_world.move(self.pose, v, w, r.action_duration, r.radius)
        self.path_length += travelled
        self._place_robot()
        return action

    # ---- task ------------------------------------------------------------------------------------
    def distance_to_goal(self) -> float:
        g = self.episode.goal.position
        return math.hypot(g[0] - self.pose.x, g[1] - self.pose.y)

    def geodesic_to_goal(self) -> float:
        r, c = self.gt_map.world_to_cell(self.pose.x, self.pose.y)
        if not self.gt_map.in_bounds(r, c) or not np.isfinite(self._goal_distance[r, c]):
            return self.distance_to_goal()
        return float(self._goal_distance[r, c])

    def T_world_base(self) -> np.ndarray:
        return se2_to_matrix(self.pose.x, self.pose.y, self.pose.yaw)

    def evaluate(self) -> dict:
        d = self.distance_to_goal()
        T_wb = self.T_world_base()
        return dict(
            success=torch.tensor([d <= self.episode.goal.radius and not self.collided]),
            fail=torch.tensor([self.collided]),
            collision=torch.tensor([self.collided]),
            distance_to_goal=torch.tensor([d], dtype=torch.float32),
            geodesic_to_goal=torch.tensor([self.geodesic_to_goal()], dtype=torch.float32),
            path_length=torch.tensor([self.path_length], dtype=torch.float32),
            T_world_base=torch.from_numpy(T_wb[None]).float(),
            T_world_camera=torch.from_numpy((T_wb @ self.cfg.robot.T_base_camera)[None]).float(),
        )

    def pointgoal(self) -> np.ndarray:
        g = self.episode.goal.position
        return np.array(relative_distance_angle(self.pose.x, self.pose.y, self.pose.yaw, g[0], g[1]), np.float32)

    def get_obs(self, info: dict | None = None, unflattened: bool = False):
        obs = {"pointgoal": torch.from_numpy(self.pointgoal()[None])}
        if self._obs_mode == "rgbd":
            obs.update(self._render_rgbd())
        return obs

    def _render_rgbd(self) -> dict[str, torch.Tensor]:
        """RGB-D of the robot camera. On CPU rendering with the minimal shader the textures are read
        straight from the SAPIEN camera into numpy without copies (the ManiSkill sensor path copies
        each image twice: 10 % of a 640x480 step); any other backend goes through ManiSkill's sensors."""
        sensor = self.scene.sensors[CAMERA_UID]
        if self.cfg.shader != "minimal" or self.backend.render_backend != "sapien_cpu":
            data = self._get_obs_sensor_data()[CAMERA_UID]
            return {"rgb": data["rgb"], "depth": saturate_near(data["depth"], self.cfg.robot.camera.near)}
        self.scene.update_render(update_sensors=True, update_human_render_cameras=False)
        camera = sensor.camera._render_cameras[0]
        camera.take_picture()
        color = camera.get_picture("Color")
        position = camera.get_picture("PositionSegmentation")  # camera-frame mm, OpenGL axes: depth = -z
        depth = saturate_near(
            np.multiply(position[..., 2], np.float32(-0.001), dtype=np.float32), self.cfg.robot.camera.near
        )
        rgb = cv2.cvtColor(color, cv2.COLOR_RGBA2RGB)  # 15x faster than slicing off alpha with numpy
        return {"rgb": torch.from_numpy(rgb)[None], "depth": torch.from_numpy(depth)[None]}

    def compute_dense_reward(self, obs: Any, action: torch.Tensor, info: dict):
        """habitat PointNav reward: decrease in geodesic distance + slack, success bonus, collision penalty."""
        geodesic = float(info["geodesic_to_goal"][0])
        reward = self._prev_geodesic - geodesic + self.cfg.slack_reward
        self._prev_geodesic = geodesic
        if bool(info["success"][0]):
            reward += self.cfg.success_reward
        if bool(info["collision"][0]):
            reward += self.cfg.collision_reward
        return torch.tensor([reward], dtype=torch.float32)

    def compute_sparse_reward(self, obs: Any, action: torch.Tensor, info: dict):
        return info["success"].float() * self.cfg.success_reward

    def compute_normalized_dense_reward(self, obs: Any, action: torch.Tensor, info: dict):
        return self.compute_dense_reward(obs, action, info) / self.cfg.success_reward


def make_env(
    scene: SceneSpec | str | Path,
    episodes: list[PointNavEpisode] | None = None,
    config: EnvConfig | dict | None = None,
    obs_mode: str = "rgbd",
) -> gym.Env:
    """The env as a plain gymnasium env (numpy, unbatched), with the config's step limit."""
    from mani_skill.utils.wrappers.gymnasium import CPUGymWrapper

    cfg = config if isinstance(config, EnvConfig) else EnvConfig.model_validate(config or {})
    env = gym.make(
        ENV_ID, scene=scene, episodes=episodes, config=cfg, obs_mode=obs_mode, max_episode_steps=cfg.max_episode_steps
    )
    return CPUGymWrapper(env)
