"""``safenav bench render``: env steps/s at 640x480 RGB-D vs a plain SAPIEN camera loop, same scene."""

from __future__ import annotations

import argparse
import time

import numpy as np

from toolkit.config import load_yaml_model
from toolkit.episodes.dataset import DatasetConfig, featureless_levels, scene_seed
from toolkit.robot import Action
from toolkit.scenes.generator import generate_scene
from toolkit.sim.env import CAMERA_UID, EnvConfig, make_env


def add_parser(sub) -> None:
    p = sub.add_parser("render", help="env steps/s vs raw SAPIEN fps on a demo scene")
    p.add_argument("--config", default="datasets/demo.yaml", help="dataset config whose first train scene is used")
    p.add_argument("--steps", type=int, default=50, help="steps per round")
    p.add_argument("--rounds", type=int, default=5, help="interleaved env / raw rounds (median is reported)")
    p.add_argument("--width", type=int, default=640)
    p.add_argument("--height", type=int, default=480)
    p.add_argument("--shader", default="minimal")


def run(args: argparse.Namespace) -> dict:
    cfg = load_yaml_model(args.config, DatasetConfig)
    seed = scene_seed(cfg.seed, "train", 0)
    spec = generate_scene(
        cfg.scenes, seed, "train_000", featureless_levels(cfg, cfg.splits["train"], 0, np.random.default_rng(seed))
    )
    env_cfg = EnvConfig(shader=args.shader, max_episode_steps=100_000)  # the bound: never reached
    env_cfg.robot.camera.width, env_cfg.robot.camera.height = args.width, args.height
    env = make_env(spec, config=env_cfg)
    base = env.unwrapped
    env.reset(seed=0)
    actions = [Action.TURN_LEFT] * 4 + [Action.TURN_RIGHT] * 4  # stays clear of walls, always renders
    for a in actions:  # warm-up (shader compilation happened at reset)
        env.step(int(a))
    camera = base.scene.sensors[CAMERA_UID].camera._render_cameras[0]
    textures = list(base.scene.sensors[CAMERA_UID].config.shader_config.texture_names)
    sub_scene, entity = base.scene.sub_scenes[0], base.robot_body._objs[0]

    def env_round() -> tuple[float, list]:
        poses = []
        t0 = time.perf_counter()
        for i in range(args.steps):
            _, _, term, trunc, _ = env.step(int(actions[i % len(actions)]))
            poses.append(entity.pose)
            if term or trunc:
                env.reset()
        return time.perf_counter() - t0, poses

    def raw_round(poses: list) -> float:
        """The same scene, camera and poses driven directly through SAPIEN."""
        t0 = time.perf_counter()
        for pose in poses:
            entity.set_pose(pose)
            sub_scene.update_render()
            camera.take_picture()
            for name in textures:
                camera.get_picture(name)
        return time.perf_counter() - t0

    env_times, raw_times = [], []
    for _ in range(args.rounds):  # interleaved rounds, so drift in machine load hits both alike
        dt, poses = env_round()
        env_times.append(dt)
        raw_times.append(raw_round(poses))
    env_dt, raw_dt = float(np.median(env_times)), float(np.median(raw_times))
    env.close()
    env_sps, raw_fps = args.steps / env_dt, args.steps / raw_dt
    return {
        "benchmark": "render",
        "env_steps_per_s": round(env_sps, 2),
        "raw_fps": round(raw_fps, 2),
        "ratio": round(env_sps / raw_fps, 3),
        "target_ratio": 0.8,
        "resolution": [args.width, args.height],
        "shader": args.shader,
        "backend": f"{env_cfg.sim_backend}/{env_cfg.render_backend}",
        "steps": args.steps,
        "boxes": len(spec.boxes),
        "materials": len(spec.materials),
    }
