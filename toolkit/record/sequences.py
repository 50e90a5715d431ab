"""Rendered SLAM test sequences in TUM layout (``safenav slam sequences``).

* ``tour``: the oracle drives a textured generated apartment through its rooms for >= 20 m;
* ``loop``: a rectangle of >= 15 m around a block in a textured room, back to the start and on along
  its first side (5 m) again;
* ``featureless_turn``: in a room with one plain white wall and a plain floor, the robot turns from a
  textured wall until the white wall fills its view;
* ``rotation``: a pure in-place rotation of 360 degrees in a textured room;
* ``far_wall``: a 10.5 m long room whose only texture is its far end wall, 9.3 m ahead of the camera at
  the start; the robot drives towards it in gentle arcs;
* ``zigzag``: 20 arcs that turn left and right in turn, so the constant-velocity prediction is wrong by
  two turns every frame.

Each is rendered by the environment (so with its camera model and ground truth) and written with
:class:`~toolkit.slam.tum.SequenceWriter`; ``groundtruth.txt`` holds ``T_world_camera``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path

import numpy as np

from toolkit.episodes.episode import EpisodeInfo, Goal, PointNavEpisode
from toolkit.geometry import wrap_angle, yaw_to_quat_xyzw
from toolkit.progress import progress
from toolkit.scenes.generator import FeaturelessLevels, SceneGenConfig, generate_scene
from toolkit.scenes.rooms import box_room
from toolkit.scenes.spec import SceneSpec
from toolkit.sim.env import EnvConfig, make_env
from toolkit.sim.kinematics import CollisionWorld
from toolkit.slam.camera import PinholeCamera
from toolkit.slam.tum import SequenceWriter

SEQUENCES = ("tour", "loop", "featureless_turn", "rotation", "zigzag", "far_wall", "featureless_return", "long_loop")
TOUR_LENGTH_M = 21.0  # issue #4: a textured tour of at least 20 m


def _episode(spec: SceneSpec, x: float, y: float, yaw: float, goal: tuple[float, float]) -> PointNavEpisode:
    d = max(math.hypot(goal[0] - x, goal[1] - y), 1e-3)
    return PointNavEpisode(
        episode_id="seq",
        scene_id=spec.scene_id,
        start_position=(x, y, 0.0),
        start_rotation=tuple(yaw_to_quat_xyzw(yaw)),
        goals=[Goal(position=(*goal, 0.0), radius=0.01)],
        info=EpisodeInfo(geodesic_distance=d, euclidean_distance=d),
    )


def _follow(waypoints: np.ndarray, omega_max: float, v_max: float) -> Callable:
    """Pure pursuit along a closed or open polyline with (v, omega) commands."""
    state = {"i": 0}

    def control(x: float, y: float, yaw: float):
        while state["i"] < len(waypoints) - 1 and math.hypot(*(waypoints[state["i"]] - (x, y))) < 0.35:
            state["i"] += 1
        tx, ty = waypoints[state["i"]]
        err = float(wrap_angle(math.atan2(ty - y, tx - x) - yaw))
        v = v_max if abs(err) < math.radians(20) else 0.5 * v_max
        done = state["i"] == len(waypoints) - 1 and math.hypot(tx - x, ty - y) < 0.1
        return None if done else (v, float(np.clip(2.0 * err, -omega_max, omega_max)))

    return control


def _drive(
    spec: SceneSpec,
    start: tuple[float, float, float],
    controller: Callable,
    out: Path,
    cfg: EnvConfig,
    max_steps: int,
    goal=(0.0, 0.0),
) -> Path:
    cfg = cfg.model_copy(update={"action_mode": "velocity", "max_episode_steps": max_steps + 5})
    env = make_env(spec, [_episode(spec, *start, goal)], config=cfg)
    base = env.unwrapped
    obs, info = env.reset(options={"episode_index": 0})
    cam = cfg.robot.camera
    writer = SequenceWriter(out, PinholeCamera.from_config(cam))
    with progress() as bar:  # the step budget: most sequences end before it
        task = bar.add_task(f"rendering {out.name}", total=max_steps + 1)
        for step in range(max_steps + 1):
            writer.add(step * cfg.robot.action_duration, obs["rgb"], obs["depth"], info["T_world_camera"])
            bar.advance(task)
            cmd = controller(base.pose.x, base.pose.y, base.pose.yaw)
            if cmd is None or step == max_steps:
                break
            obs, _, terminated, _, info = env.step(np.array(cmd, np.float32))
            if terminated and info["collision"]:
                break
    env.close()
    return writer.close()


def _tour(out: Path, cfg: EnvConfig, seed: int) -> Path:
    from toolkit.planning.oracle import Oracle
    from toolkit.scenes.occupancy import compute_occupancy

    spec = generate_scene(SceneGenConfig(), seed, f"tour_{seed}", FeaturelessLevels(0.0, 0.0, 0.0))
    grid = compute_occupancy(spec, cfg.robot.height)
    world = CollisionWorld(spec, cfg.robot.height)
    goals = []
    xs, ys = grid.cell_centers()
    for r in spec.rooms:  # the most open spot of every room and corridor
        inside = (xs > r.bounds[0]) & (xs < r.bounds[2]) & (ys > r.bounds[1]) & (ys < r.bounds[3])
        clearance = np.where(inside, grid.clearance, 0.0)
        row, col = np.unravel_index(int(np.argmax(clearance)), clearance.shape)
        if clearance[row, col] > cfg.robot.radius + 0.15:
            goals.append(tuple(float(v) for v in grid.cell_to_world(row, col)))
    start = goals[0]
    plan = (goals[1:] + goals[:1]) * 8
    state = {"k": 0, "oracle": None, "last": start, "travelled": 0.0}

    def controller(x, y, yaw):
        state["travelled"] += math.hypot(x - state["last"][0], y - state["last"][1])
        state["last"] = (x, y)
        if state["travelled"] >= TOUR_LENGTH_M:
            return None
        while state["k"] < len(plan) and math.hypot(plan[state["k"]][0] - x, plan[state["k"]][1] - y) < 0.3:
            state["k"] += 1
            state["oracle"] = None
        if state["k"] >= len(plan):
            return None
        if state["oracle"] is None:
            state["oracle"] = Oracle(grid, cfg.robot, plan[state["k"]], world)  # never collides
        a = int(state["oracle"].act(x, y, yaw))
        return cfg.robot.velocities(a)

    return _drive(spec, (*start, 0.0), controller, out, cfg, max_steps=600)


def _loop(out: Path, cfg: EnvConfig, laps: int = 1) -> Path:
    """Around a block in a textured room ``laps`` times, then along the first side again (``long_loop``: 6 laps,
    about 1,100 frames, the per-frame cost of a map that keeps being revisited)."""
    spec = box_room(
        7.0,
        5.5,
        walls=("brick", "terrazzo", "gravel", "terrazzo2"),
        floor="wood",
        block=(3.0, 1.8),
        scene_id="loop_room",
    )
    x0, y0, x1, y1 = 1.0, 1.0, 6.0, 4.5  # a 17 m rectangle around the block, rounded at the corners
    pts = []
    for (ax, ay), (bx, by) in zip(
        [(x0, y0), (x1, y0), (x1, y1), (x0, y1)], [(x1, y0), (x1, y1), (x0, y1), (x0, y0)], strict=True
    ):
        for s in np.linspace(0, 1, 12, endpoint=False):
            pts.append((ax + s * (bx - ax), ay + s * (by - ay)))
    # once around, then along the first side again: after the loop closes the robot keeps going on the
    # corrected old map, as a robot revisiting a place does (closure without revisit shows little)
    pts = np.array(pts[1:] + pts * (laps - 1) + pts[:13], float)
    r = cfg.robot
    return _drive(spec, (x0 + 0.3, y0, 0.0), _follow(pts, r.omega, r.v_max), out, cfg, max_steps=360 * laps)


def _featureless_turn(out: Path, cfg: EnvConfig, turn: float = math.pi + 0.6) -> Path:
    """Turning right on the spot from the north wall (brick) past the east wall (gravel) to the white south
    wall: the track is lost. With ``turn`` beyond 2 pi (featureless_return) it goes on to the west wall
    (terrazzo, never seen: relocalisation has nothing to find, a new map starts) and north again (the first
    map's wall: a loop merges the maps)."""
    spec = box_room(
        4.0, 4.0, walls=("white", "brick", "terrazzo", "gravel"), floor="plain_floor", scene_id="white_wall_room"
    )
    r = cfg.robot
    state = {"turned": 0.0}

    def controller(x, y, yaw):
        state["turned"] += r.omega * r.action_duration
        return None if state["turned"] > turn else (0.0, -r.omega)

    steps = int(turn / (r.omega * r.action_duration)) + 3
    return _drive(spec, (2.0, 1.5, math.pi / 2), controller, out, cfg, max_steps=steps)


def _rotation(out: Path, cfg: EnvConfig) -> Path:
    spec = box_room(
        5.0, 4.0, walls=("brick", "terrazzo", "gravel", "terrazzo2"), floor="tiles", scene_id="rotation_room"
    )
    r = cfg.robot
    steps = int(round(2 * math.pi / (r.omega * r.action_duration)))
    state = {"n": 0}

    def controller(x, y, yaw):
        state["n"] += 1
        return None if state["n"] > steps else (0.0, r.omega)

    return _drive(spec, (2.5, 2.0, 0.0), controller, out, cfg, max_steps=steps + 1)


def _zigzag(out: Path, cfg: EnvConfig) -> Path:
    spec = box_room(
        5.0, 4.0, walls=("brick", "terrazzo", "gravel", "terrazzo2"), floor="tiles", scene_id="rotation_room"
    )
    r = cfg.robot
    state = {"n": 0}

    def controller(x, y, yaw):  # arcs that alternate left and right every step: the motion model is 2 turns off
        state["n"] += 1
        return None if state["n"] > 20 else (0.5 * r.v_max, r.omega if state["n"] % 2 else -r.omega)

    return _drive(spec, (1.5, 2.0, 0.0), controller, out, cfg, max_steps=21)


def render_sequence(name: str, out: str | Path, config: EnvConfig | None = None, seed: int = 3) -> Path:
    """Render the named test sequence into ``out`` (a TUM folder). The default camera sits at the base's
    centre (``mount_forward`` 0), so that the rotation sequence is a pure camera rotation and the SLAM
    figures stay comparable across robot mounts."""
    cfg = config or EnvConfig(robot={"camera": {"mount_forward": 0.0}})
    out = Path(out)
    makers = {
        "tour": lambda: _tour(out, cfg, seed),
        "loop": lambda: _loop(out, cfg),
        "long_loop": lambda: _loop(out, cfg, laps=6),
        "featureless_turn": lambda: _featureless_turn(out, cfg),
        "featureless_return": lambda: _featureless_turn(out, cfg, 2 * math.pi + math.radians(60)),
        "rotation": lambda: _rotation(out, cfg),
        "zigzag": lambda: _zigzag(out, cfg),
        "far_wall": lambda: _far_wall(out, cfg),
    }
    if name not in makers:
        raise ValueError(f"unknown sequence '{name}'; use one of {SEQUENCES}")
    return makers[name]()


def _far_wall(out: Path, cfg: EnvConfig) -> Path:
    spec = box_room(
        10.5, 3.0, walls=("white", "white", "white", "brick"), floor="plain_floor", scene_id="far_wall_room"
    )
    r = cfg.robot
    state = {"n": 0}

    def controller(x, y, yaw):  # forward, in arcs a quarter of a turn wide to either side
        state["n"] += 1
        return None if state["n"] > 12 else (r.v_max, 0.25 * r.omega * (1 if (state["n"] // 3) % 2 else -1))

    return _drive(spec, (1.2, 1.5, 0.0), controller, out, cfg, max_steps=13)
