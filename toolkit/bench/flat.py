"""``safenav bench flat``: steps per second of the flat simulator (no renderer) with the mode experts driving
and labelling (a ``flat_dagger`` round 0) and with scan-reading networks driving (a later round), one process."""

from __future__ import annotations

import argparse
import time

import numpy as np

from toolkit.config import load_yaml_model
from toolkit.episodes.dataset import DatasetConfig
from toolkit.experts.safe import SafeExpertConfig
from toolkit.flat.dagger import FlatEpisode, flat_scene
from toolkit.flat.world import FlatWorld
from toolkit.planning.shield import ActionShield, ShieldConfig
from toolkit.rl.imitation import FlatConfig
from toolkit.rl.map_rays import MapRaysConfig
from toolkit.rl.observations import ObservationConfig
from toolkit.rl.planner import PolicyConfig
from toolkit.rl.scan import ScanConfig
from toolkit.sim.kinematics import Pose2D


def add_parser(sub) -> None:
    p = sub.add_parser("flat", help="flat-simulator steps/s: experts driving and labelling, networks driving")
    p.add_argument("--config", default="datasets/pointnav-safenav.yaml", help="dataset config of the apartments")
    p.add_argument("--scenes", type=int, default=2, help="training apartments (generated, not rendered)")
    p.add_argument("--episodes", type=int, default=5, help="episodes per apartment and driver")
    p.add_argument("--max-steps", type=int, default=300)


def run(args: argparse.Namespace) -> dict:
    import torch

    torch.set_num_threads(1)
    torch.manual_seed(0)  # the untrained networks that drive: the same every run
    dataset = load_yaml_model(args.config, DatasetConfig)
    obs = ObservationConfig(scan=ScanConfig(bins=24), map_rays=MapRaysConfig(count=24))
    policy = PolicyConfig(modes=("normal", "collision_avoidance"), observation=obs)
    nets = {m: policy.make_network(m).eval() for m in policy.modes}
    expert = SafeExpertConfig.model_validate({"experts": {"normal": "search"}})
    out: dict = {"bench": "flat", "scenes": args.scenes, "episodes_per_scene": args.episodes}
    for driver, drive in (("experts", None), ("networks", nets)):
        steps, frames, seconds = 0, 0, 0.0
        for index in range(args.scenes):
            spec, grid, episodes = flat_scene(dataset, index, args.episodes)  # generation is not timed
            world = FlatWorld(spec, dataset.robot, grid)
            for ep in episodes:
                start = Pose2D(float(ep.start_position[0]), float(ep.start_position[1]), float(ep.start_yaw))
                run_ = FlatEpisode(world, policy, expert, start, ep.goal.position)
                t0 = time.perf_counter()
                got, row = run_.run(drive, args.max_steps, 0.1, np.random.default_rng(0), dataset.episodes.goal_radius)
                seconds += time.perf_counter() - t0
                steps, frames = steps + row["steps"], frames + len(got)
        out[f"{driver}_steps"] = steps
        out[f"{driver}_steps_per_s"] = round(steps / max(seconds, 1e-9), 1)
        out[f"{driver}_labelled_frames_per_s"] = round(frames / max(seconds, 1e-9), 1)
    return out


def add_policy_parser(sub) -> None:
    p = sub.add_parser(
        "flat-policy", help="a checkpoint's flat-world outcomes on training-stream apartments it was not trained on"
    )
    p.add_argument("checkpoint", help="a policy.pt whose modes read the scan")
    p.add_argument("--config", default="datasets/pointnav-safenav.yaml", help="dataset config of the apartments")
    p.add_argument("--first", type=int, default=300, help="the first apartment index (flat runs train on 0-199)")
    p.add_argument("--scenes", type=int, default=10)
    p.add_argument("--episodes", type=int, default=10, help="episodes per apartment")
    p.add_argument("--max-steps", type=int, default=500)
    p.add_argument("--waypoints", default="path", choices=("path", "seen_map"), help="FlatConfig.waypoints")
    p.add_argument("--expert-knowledge", default="world", choices=("world", "seen"), help="FlatConfig.expert_knowledge")
    p.add_argument(
        "--shield-steps", type=int, default=0, help="the nav-map shield on the seen map: ShieldConfig.steps (0: off)"
    )
    p.add_argument("--shield-margin", type=float, default=0.02, help="ShieldConfig.margin, m")
    p.add_argument("--shield-escape", action="store_true", help="ShieldConfig.escape")
    p.add_argument("--lost-share", type=float, default=0.0, help="FlatConfig.lost_share (0: no tracking loss)")
    p.add_argument(
        "--experts", action="store_true", help="the mode experts drive instead (the checkpoint gives the inputs)"
    )


def run_policy(args: argparse.Namespace) -> dict:
    """Drive the checkpoint's scan-reading modes (most likely action; the other flat modes by their experts)."""
    import collections

    import torch

    from toolkit.flat.dagger import FLAT_MODES
    from toolkit.rl.planner import networks_from_checkpoint, read_checkpoint

    torch.set_num_threads(1)
    dataset = load_yaml_model(args.config, DatasetConfig)
    ck = read_checkpoint(args.checkpoint)
    policy = PolicyConfig.model_validate(ck["config"])
    nets = {
        m: n.float().eval()
        for m, n in networks_from_checkpoint(ck, policy).items()
        if m in FLAT_MODES and policy.observation.scan.used_by(m)
    }
    expert = SafeExpertConfig.model_validate({"experts": {"normal": "search"}})
    flat = FlatConfig(
        waypoints=args.waypoints,
        lost_share=args.lost_share,
        expert_knowledge=args.expert_knowledge,
    )
    shield = None
    if args.shield_steps:
        cfg = ShieldConfig(enabled=True, steps=args.shield_steps, margin=args.shield_margin, escape=args.shield_escape)
        shield = ActionShield(dataset.robot, cfg)
    outcomes: collections.Counter = collections.Counter()
    by_mode: collections.Counter = collections.Counter()
    t0, steps = time.perf_counter(), 0
    for index in range(args.first, args.first + args.scenes):
        spec, grid, episodes = flat_scene(dataset, index, args.episodes)
        world = FlatWorld(spec, dataset.robot, grid)
        for ep in episodes:
            start = Pose2D(float(ep.start_position[0]), float(ep.start_position[1]), float(ep.start_yaw))
            run_ = FlatEpisode(world, policy, expert, start, ep.goal.position, flat)
            trace: list = []
            driver, success_m = None if args.experts else nets, dataset.episodes.goal_radius
            _, row = run_.run(driver, args.max_steps, 0.0, np.random.default_rng(0), success_m, trace, shield)
            outcomes[row["outcome"]] += 1
            steps += row["steps"]
            if row["outcome"] != "success" and trace:
                by_mode[f"{row['outcome']}_in_{trace[-1][1].value}"] += 1
    return {
        "bench": "flat-policy",
        "checkpoint": args.checkpoint,
        "driver": "experts" if args.experts else "networks",
        "apartments": [args.first, args.first + args.scenes - 1],
        "episodes": sum(outcomes.values()),
        "waypoints": args.waypoints,
        "lost_share": args.lost_share,
        "expert_knowledge": args.expert_knowledge,
        "shield": {"steps": args.shield_steps, "margin": args.shield_margin, "escape": args.shield_escape}
        if args.shield_steps
        else None,
        **{k: outcomes[k] for k in ("success", "collision", "tracking_failure", "timeout")},
        "failures_by_last_mode": dict(sorted(by_mode.items())),
        "steps_per_s": round(steps / (time.perf_counter() - t0), 1),
    }
