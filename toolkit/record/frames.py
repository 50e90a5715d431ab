"""The per-frame table of a recorded episode (``frames.parquet``): schema, units and frames.

One row per rendered frame, in order. Frames: ``gt_*`` is the simulator's ground truth in the *world*
frame of the scene; ``slam_*`` is the navigation stack's estimate in the *map* frame (the base frame at
the episode start, z up) -- NaN when the recording ran without SLAM. Camera poses are the optical
frame (x right, y down, z forward) as TUM writes them (translation m, quaternion x y z w); base poses
are planar (x, y m, yaw rad). Angles are left-positive in [-pi, pi).
"""

from __future__ import annotations

import json
import math

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from toolkit.errors import DataError
from toolkit.geometry import relative_distance_angle
from toolkit.planning.loop import StepRecord
from toolkit.rl.rewards import depth_stats
from toolkit.se3 import to_tum

# name, arrow type, unit / meaning (docs/datasets.md is generated from the same list)
COLUMNS: list[tuple[str, pa.DataType, str]] = [
    ("frame", pa.int32(), "index of the frame in the episode"),
    ("timestamp", pa.float64(), "s since the episode start (the file names of rgb/ and depth/)"),
    ("action", pa.int8(), "discrete action taken at this frame (0 forward, 1 left, 2 right, 3 back); -1: none"),
    ("action_v", pa.float32(), "commanded linear velocity, m/s (NaN on the last frame)"),
    ("action_omega", pa.float32(), "commanded angular velocity, rad/s (NaN on the last frame)"),
    ("mode", pa.string(), "movement mode that chose the action ('' unless a mode policy drives)"),
    *[
        (f"gt_{k}", pa.float64(), "ground-truth camera pose in the world frame (m / quaternion)")
        for k in ("tx", "ty", "tz", "qx", "qy", "qz", "qw")
    ],
    ("gt_base_x", pa.float64(), "ground-truth base position, world frame, m"),
    ("gt_base_y", pa.float64(), "ground-truth base position, world frame, m"),
    ("gt_base_yaw", pa.float64(), "ground-truth base heading, world frame, rad"),
    *[
        (f"slam_{k}", pa.float64(), "estimated camera pose in the map frame (NaN without SLAM)")
        for k in ("tx", "ty", "tz", "qx", "qy", "qz", "qw")
    ],
    ("est_base_x", pa.float64(), "the stack's base position in the map frame, m"),
    ("est_base_y", pa.float64(), "the stack's base position in the map frame, m"),
    ("est_base_yaw", pa.float64(), "the stack's base heading in the map frame, rad"),
    ("n_features", pa.int32(), "ORB features of the frame (the SLAM's extractor, 1000 max)"),
    ("n_features_depth", pa.int32(), "ORB features of the frame with valid depth"),
    ("tracking_state", pa.string(), "NOT_INITIALIZED | OK | RECENTLY_LOST | LOST (or the ground-truth proxy's)"),
    ("n_inliers", pa.int32(), "pose inliers of the tracked frame (proxy: features with depth)"),
    ("keyframe", pa.bool_(), "the SLAM made this frame a keyframe"),
    ("depth_min", pa.float32(), "smallest valid depth, m"),
    ("depth_mean", pa.float32(), "mean valid depth, m"),
    ("collision", pa.bool_(), "the step that led to this frame collided"),
    ("reward", pa.float32(), "the driving policy's reward on arriving at this frame (NaN if none)"),
    ("reward_terms", pa.string(), "JSON object of the reward's terms (eq. 7-24), '{}' if none"),
    ("waypoint_x", pa.float64(), "local waypoint, map frame, m (NaN on the last frame)"),
    ("waypoint_y", pa.float64(), "local waypoint, map frame, m"),
    ("waypoint_distance", pa.float32(), "o_dis to the waypoint, m (eq. 5)"),
    ("waypoint_angle", pa.float32(), "o_angle to the waypoint, rad (eq. 6)"),
    ("waypoint_is_goal", pa.bool_(), "the waypoint is the goal"),
    ("goal_distance", pa.float32(), "distance to the goal from the stack's pose, m"),
    ("goal_angle", pa.float32(), "bearing of the goal from the stack's pose, rad"),
    ("gt_goal_distance", pa.float32(), "ground-truth Euclidean distance to the goal, m"),
]
# written with `labels: expert` (toolkit.experts.labels); -1 / '' / NaN otherwise
LABEL_COLUMNS: list[tuple[str, pa.DataType, str]] = [
    ("expert_mode", pa.string(), "the mode the paper's switching picks at this frame (d_min, N_track, Table 1)"),
    ("expert_normal", pa.int8(), "normal-mode expert action: ground-truth path to the held waypoint (-1: none)"),
    ("expert_collision_avoidance", pa.int8(), "collision-avoidance expert action (-1: none)"),
    (
        "expert_tracking_failure_avoidance",
        pa.int8(),
        "tracking-failure-avoidance expert action, incl. 3 back (-1: none)",
    ),
    ("trackability_predicted", pa.float32(), "ORB features with depth the scene's trackability map predicts here"),
]
NO_LABELS = {
    "expert_mode": "",
    "expert_normal": -1,
    "expert_collision_avoidance": -1,
    "expert_tracking_failure_avoidance": -1,
    "trackability_predicted": float("nan"),
}
COLUMNS += LABEL_COLUMNS
SCHEMA = pa.schema([pa.field(n, t) for n, t, _ in COLUMNS])
NAN = float("nan")


def _tum(T) -> list[float]:
    return list(to_tum(np.asarray(T, float)))


def frame_row(rec: StepRecord, far: float, with_slam: bool, labels: dict | None = None) -> dict:
    """The table row of one loop frame (``labels``: the expert label columns, if labelled)."""
    info, p = rec.info, rec.perception
    T_wc = np.asarray(info["T_world_camera"], float).reshape(4, 4)
    T_wb = np.asarray(info["T_world_base"], float).reshape(4, 4)
    row: dict = {"frame": rec.step, "timestamp": rec.t}
    a = rec.action
    if a is None:
        row.update(action=-1, action_v=NAN, action_omega=NAN)
    elif np.ndim(a) == 0:
        v, w = rec.stack.robot.velocities(int(a))
        row.update(action=int(a), action_v=v, action_omega=w)
    else:
        row.update(action=-1, action_v=float(a[0]), action_omega=float(a[1]))
    row["mode"] = rec.planner_info.get("mode", "")
    row.update({f"gt_{k}": v for k, v in zip(("tx", "ty", "tz", "qx", "qy", "qz", "qw"), _tum(T_wc), strict=True)})
    row.update(gt_base_x=T_wb[0, 3], gt_base_y=T_wb[1, 3], gt_base_yaw=math.atan2(T_wb[1, 0], T_wb[0, 0]))
    slam = _tum(p.slam.T_world_camera) if with_slam and p.slam is not None else [NAN] * 7
    row.update({f"slam_{k}": v for k, v in zip(("tx", "ty", "tz", "qx", "qy", "qz", "qw"), slam, strict=True)})
    row.update(est_base_x=p.pose[0], est_base_y=p.pose[1], est_base_yaw=p.pose[2])
    row.update(
        n_features=p.n_features,
        n_features_depth=int((p.features.depth > 0).sum()),
        tracking_state=p.state.value,
        n_inliers=p.n_inliers,
        keyframe=bool(p.slam.is_keyframe) if p.slam is not None else False,
    )
    d_min, d_avg = depth_stats(rec.obs["depth"], far)
    row.update(depth_min=d_min, depth_mean=d_avg, collision=rec.collided)
    row["reward"] = rec.planner_info.get("reward", NAN)
    row["reward_terms"] = json.dumps(rec.planner_info.get("reward_terms", {}), sort_keys=True)
    wp = rec.waypoint
    if wp is None:
        row.update(waypoint_x=NAN, waypoint_y=NAN, waypoint_distance=NAN, waypoint_angle=NAN, waypoint_is_goal=False)
    else:
        row.update(
            waypoint_x=float(wp.xy[0]),
            waypoint_y=float(wp.xy[1]),
            waypoint_distance=wp.distance,
            waypoint_angle=wp.angle,
            waypoint_is_goal=wp.is_goal,
        )
    gd, ga = relative_distance_angle(*p.pose, *map(float, rec.stack.goal))
    row.update(goal_distance=gd, goal_angle=ga, gt_goal_distance=float(np.asarray(info["distance_to_goal"]).ravel()[0]))
    row.update(labels or NO_LABELS)
    return row


def to_table(rows: list[dict]) -> pa.Table:
    return pa.Table.from_pylist(rows, schema=SCHEMA)


def read_frames_table(folder, columns: list[str] | None = None) -> pa.Table:
    """An episode folder's ``frames.parquet``, with one clear error for a missing, damaged or foreign file."""
    from pathlib import Path

    path = Path(folder) / "frames.parquet"
    try:
        table = pq.read_table(path, columns=columns)
    except (OSError, ValueError, pa.ArrowException) as e:
        raise DataError(
            f"{path} is missing or not a readable parquet file ({str(e).splitlines()[0][:100]}); "
            "check the dataset with `safenav dataset verify DATASET` or record the episode again"
        ) from e
    missing = {"frame", "timestamp"} - set(table.column_names) if columns is None else set()
    if missing:
        raise DataError(f"{path} is not a frames table of `safenav record` (no {sorted(missing)} columns)")
    return table


def read_episode_info(folder) -> dict:
    """An episode folder's ``episode.json`` (spec, outcome, frame count), with one clear error if damaged."""
    from pathlib import Path

    path = Path(folder) / "episode.json"
    try:
        info = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError) as e:
        raise DataError(f"{path} is missing or not valid JSON ({e}); record the episode again") from e
    if not isinstance(info, dict) or not isinstance(info.get("outcome"), dict):
        raise DataError(f"{path} is not the episode.json of `safenav record` (no outcome object)")
    return info
