"""``safenav bench texture``: how well the flat simulator's texture bins stand in for the rendered ones.

Drives episodes of a rendered dataset split with a fixed, seeded mix of forward steps and turns; per frame it
extracts the SLAM's ORB features (the navigation loop's extractor and settings), reads the texture bins the
loop gives a network (:func:`toolkit.rl.scan.keypoint_texture`) and those the flat world casts from the scene
alone (:meth:`toolkit.flat.world.FlatWorld.texture`), and reports their agreement and how the flat texture
share relates to the frame's features with depth (what RGB-D tracking can use): the basis for a
``flat.lost_share`` (docs/policies.md). Use a training split: the calibration must not look at val or test.
"""

from __future__ import annotations

import argparse
import math

import cv2
import numpy as np

from toolkit.episodes.dataset import load_split
from toolkit.episodes.episode import group_by_scene
from toolkit.flat.world import FlatWorld
from toolkit.rl.scan import ScanConfig, keypoint_texture
from toolkit.robot import Action
from toolkit.scenes.spec import SceneSpec
from toolkit.sim.kinematics import Pose2D
from toolkit.slam.config import SlamConfig
from toolkit.slam.features import ORBExtractor

SHARE_EDGES = (0.0, 0.1, 0.2, 0.3, 0.5, 0.75, 1.01)


def _pearson(a: np.ndarray, b: np.ndarray) -> float | None:
    """Pearson's r, None where either side is constant (all views equally textured)."""
    if np.std(a) == 0 or np.std(b) == 0:
        return None
    return round(float(np.corrcoef(a, b)[0, 1]), 3)


def add_parser(sub) -> None:
    p = sub.add_parser("texture", help="flat-world texture bins against the rendered frames' ORB keypoints")
    p.add_argument("--dataset", default="data/pointnav-safenav", help="a generated dataset (rendered scenes)")
    p.add_argument("--split", default="train", help="its split to drive (a training split: no tuning on val)")
    p.add_argument("--episodes", type=int, default=4, help="episodes per scene")
    p.add_argument("--steps", type=int, default=40, help="steps driven per episode")
    p.add_argument("--bins", type=int, default=24)


def run(args: argparse.Namespace) -> dict:
    from toolkit.sim.env import make_env

    episodes, scenes = load_split(args.dataset, args.split)
    cfg = ScanConfig(bins=args.bins, texture=True)
    extractor = ORBExtractor.from_config(SlamConfig().orb)
    rng = np.random.default_rng(0)
    flat_bins, loop_bins, n_depth = [], [], []
    for scene, eps in sorted(group_by_scene(episodes).items()):
        spec = SceneSpec.load(scenes[scene])
        env = make_env(spec, eps[: args.episodes])
        base = env.unwrapped
        world = FlatWorld(spec, base.cfg.robot, base.gt_map)
        camera = base.cfg.robot.camera
        try:
            for i in range(min(args.episodes, len(eps))):
                obs, info = env.reset(options={"episode_index": i})
                for _ in range(args.steps):
                    T = np.asarray(info["T_world_base"], float).reshape(4, 4)
                    pose = Pose2D(T[0, 3], T[1, 3], math.atan2(T[1, 0], T[0, 0]))
                    f = extractor.detect(cv2.cvtColor(obs["rgb"], cv2.COLOR_RGB2GRAY), obs["depth"])
                    loop_bins.append(keypoint_texture(f.uv, f.depth, camera, cfg))
                    flat_bins.append(world.texture(pose, cfg))
                    n_depth.append(int((f.depth > 0).sum()))
                    action = Action.FORWARD if rng.random() < 0.5 else (Action.TURN_LEFT, Action.TURN_RIGHT)[i % 2]
                    obs, _, term, trunc, info = env.step(int(action))
                    if term or trunc:
                        break
        finally:
            env.close()
    flat, loop, feats = np.array(flat_bins), np.array(loop_bins), np.array(n_depth)
    share = flat.mean(axis=1)
    rows = {}
    for lo, hi in zip(SHARE_EDGES[:-1], SHARE_EDGES[1:], strict=True):
        sel = (share >= lo) & (share < hi)
        if sel.any():
            q = np.quantile(feats[sel], [0.1, 0.5, 0.9]).round().astype(int).tolist()
            rows[f"{lo:.2f}-{min(hi, 1.0):.2f}"] = {"frames": int(sel.sum()), "features_with_depth_p10_p50_p90": q}
    return {
        "bench": "texture",
        "dataset": args.dataset,
        "split": args.split,
        "frames": len(feats),
        "bin_mean_abs_error": round(float(np.abs(flat - loop).mean()), 3),
        "bin_agreement_at_0.5": round(float(((flat >= 0.5) == (loop >= 0.5)).mean()), 3),
        "share_pearson_r": _pearson(share, loop.mean(axis=1)),
        "share_vs_features_pearson_r": _pearson(share, feats),
        "features_by_flat_share": rows,
    }
