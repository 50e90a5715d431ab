"""DAgger for the scan-reading modes in the flat simulator (``kind: flat_dagger`` phases of ``safenav train``).

Round 0: the mode experts drive (with ``expert_noise``: a share of the steps takes a random collision-free
action, DART-style, so that the states just off their route are labelled too). Every later round: the
current networks drive, most likely action, and the experts label every frame they visit; the modes are then
cloned again on all the frames so far (Ross et al. 2011, with beta = 1 in round 0 and 0 after). A round of a
few hundred episodes takes minutes, not the hours of rendered DAgger (:mod:`toolkit.imitate`).

The episode loop mirrors the navigation loop (:func:`toolkit.planning.loop.run_episode`) where the learned
modes see it: a waypoint ``d_s`` ahead on the path to the goal, held for ``k`` steps or until within D_wp,
re-expressed from the pose each step; the paper's switching from d_min (tracking-failure avoidance never
fires: the flat world has no views to lose); the labels of :class:`toolkit.experts.labels.ExpertLabeler`
(normal: along the ground-truth path to the held waypoint; collision avoidance: clearance and progress on
the goal's field) with the experts judging views on the map (``views: map``: nothing here renders). The
waypoint comes from the ground-truth path, where the navigation loop plans A* on its own map: a documented
difference (docs/policies.md).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import torch

from toolkit.episodes.dataset import DatasetConfig, SplitConfig, featureless_levels, scene_seed
from toolkit.episodes.sampler import sample_episodes
from toolkit.errors import DataError
from toolkit.experts.field import CostField
from toolkit.experts.labels import WaypointFields
from toolkit.experts.modes import ModeExperts
from toolkit.experts.safe import SafeExpertConfig
from toolkit.flat.known import SeenKnowledge
from toolkit.flat.world import FlatViews, FlatWorld
from toolkit.geometry import relative_distance_angle
from toolkit.planning.astar import plan_on_map
from toolkit.planning.local import NavMapView
from toolkit.planning.path import Waypoint, local_waypoint
from toolkit.planning.shield import ActionShield
from toolkit.planning.stack import StackConfig
from toolkit.rl.imitation import FlatConfig
from toolkit.rl.modes import Mode, ModeSwitch
from toolkit.rl.networks import ModeNetwork
from toolkit.rl.observations import batch, mode_inputs
from toolkit.rl.planner import PolicyConfig
from toolkit.robot import Action
from toolkit.scenes.generator import generate_scene
from toolkit.scenes.occupancy import compute_occupancy
from toolkit.sim.kinematics import Pose2D

FLAT_MODES = (Mode.NORMAL, Mode.COLLISION_AVOIDANCE)
OUTCOMES = ("success", "collision", "tracking_failure", "timeout")
NO_TRACKING_LOSS = 10**6  # N_track in the flat world: tracking-failure avoidance never fires
SEEN_MAP_PLANNER = StackConfig()  # A* on the seen map plans as the navigation loop does by default


_SCENES: dict[tuple, tuple] = {}
SCENES_KEPT = 256  # generated apartments kept per process (~0.5 MB each): PPO iterations draw them again and again


def flat_scene(dataset: DatasetConfig, index: int, episodes: int) -> tuple:
    """(spec, ground-truth grid, episodes) of training apartment ``index`` of the dataset's train stream (the
    apartments the dataset's train split holds, and as many more as asked: the val and test streams are
    others), generated without rendering; the last ``SCENES_KEPT`` are kept in this process."""
    key = (dataset.seed, index, episodes)
    if key not in _SCENES:
        while len(_SCENES) >= SCENES_KEPT:
            _SCENES.pop(next(iter(_SCENES)))
        seed = scene_seed(dataset.seed, "train", index)
        rng = np.random.default_rng(seed)
        levels = featureless_levels(dataset, dataset.splits.get("train", SplitConfig()), index, rng)
        scene_id = f"flat_{index:03d}"
        spec = generate_scene(dataset.scenes, seed, scene_id, levels, robot_height=dataset.robot.height)
        grid = compute_occupancy(spec, dataset.robot.height, dataset.scenes.grid_resolution)
        eps = sample_episodes(grid, scene_id, episodes, dataset.episodes, dataset.robot.radius, seed=seed + 1)
        _SCENES[key] = (spec, grid, eps)
    return _SCENES[key]


def read_dataset_config(dataset_dir: str | Path) -> DatasetConfig:
    """The generation config of a dataset (its apartments' streams, episode rules, robot)."""
    path = Path(dataset_dir) / "dataset.json"
    try:
        return DatasetConfig.model_validate(json.loads(path.read_text())["config"])
    except (OSError, ValueError, KeyError) as e:
        raise DataError(f"{path} is missing or unreadable ({e}); generate the dataset with `safenav generate`") from e


class FlatEpisode:
    """One episode in the flat world: the learned modes' inputs and the experts' labels at every step."""

    def __init__(
        self,
        world: FlatWorld,
        policy: PolicyConfig,
        expert: SafeExpertConfig,
        start: Pose2D,
        goal,
        flat: FlatConfig | None = None,
    ):
        """``flat``: the flat world's settings the episode reads (``lost_share``, ``lost_steps``, ``waypoints``,
        ``expert_knowledge``; default: FlatConfig's)."""
        flat = flat or FlatConfig()
        self.world, self.policy, self.lost_share, self.lost_steps = world, policy, flat.lost_share, flat.lost_steps
        self.plan_on_seen = flat.waypoints == "seen_map"
        g = world.grid
        self.known = None
        if flat.expert_knowledge == "seen":
            self.known = SeenKnowledge(world.seen, g.resolution, g.origin, world.robot.radius)
        robot = world.robot
        # the experts judge views by the flat texture where the world can lose the track, else not at all
        views = FlatViews(world, policy.observation.scan) if self.lost_share > 0 else None
        experts_cfg = expert.experts.model_copy(update={"views": "rendered" if views else "map"})
        self.experts = ModeExperts(world.grid, world.collision, robot, None, experts_cfg, views)
        self.experts_args = (robot, None, experts_cfg, views)
        self.goal = np.asarray(goal, float)[:2]
        self.goal_field = CostField(world.grid, robot.radius, tuple(self.goal), None, expert.path)
        self.switch = ModeSwitch(policy.switch, tuple(m for m in policy.modes if m in FLAT_MODES))
        self.start = start
        self.waypoint_fields = WaypointFields(world.grid, robot.radius)

    def waypoint(self, pose: Pose2D) -> Waypoint:
        if self.plan_on_seen:  # the navigation loop's planner (StackConfig's defaults) on the seen map
            g, stack = self.world.grid, SEEN_MAP_PLANNER
            inflation = self.world.robot.radius + stack.inflation_margin
            xy = (pose.x, pose.y)
            path = plan_on_map(
                self.world.seen, g.origin, g.resolution, xy, self.goal, inflation, stack.unknown_cost
            ).path
        else:
            path = self.goal_field.path(pose.x, pose.y)
        return local_waypoint(path, pose.x, pose.y, pose.yaw, self.goal)

    def label(self, mode: Mode, pose: Pose2D, wp: Waypoint) -> Action:
        if self.known is not None:  # the experts know what the robot has seen, and search towards the waypoint
            grid, collision = self.known.around(pose.x, pose.y)
            experts = ModeExperts(grid, collision, *self.experts_args)
            field = self.known.field_to(grid, wp.xy)
            if mode is Mode.NORMAL:
                return experts.normal(pose, field)
            return experts.collision_avoidance(pose, field)
        if mode is Mode.NORMAL:
            field = self.goal_field if wp.is_goal else self.waypoint_fields.to(wp.xy, pose.x, pose.y)
            return self.experts.normal(pose, field)
        return self.experts.collision_avoidance(pose, self.goal_field)

    # ---- the episode loop, in steps (DAgger's run and PPO's rollouts share it) ------------------------
    def reset(self) -> None:
        """Back to the start pose, with an empty seen map and no waypoint."""
        self.world.reset_map()
        self.switch.reset()
        self.pose, self.wp, self.held = self.start, None, 0
        self.steps, self.path_m = 0, 0.0
        self.modes_used = {m.value: 0 for m in FLAT_MODES}
        self._depth: tuple[Pose2D, tuple[float, float]] | None = None
        self._texture: tuple[Pose2D, np.ndarray] | None = None
        self.sparse = 0  # steps in a row whose view had too little texture

    def at_goal(self, success_m: float) -> bool:
        return math.hypot(self.pose.x - self.goal[0], self.pose.y - self.goal[1]) < success_m

    def perceive(self) -> tuple[Mode, Waypoint]:
        """Observe from the current pose: the seen map grows, the waypoint is drawn (or re-expressed) and the
        paper's switching picks this step's mode."""
        world, pose = self.world, self.pose
        world.observe(pose)
        if self.wp is None:
            self.wp, self.held = self.waypoint(pose), 0
        d, a = relative_distance_angle(pose.x, pose.y, pose.yaw, float(self.wp.xy[0]), float(self.wp.xy[1]))
        self.wp = Waypoint(self.wp.xy, d, a, self.wp.is_goal)
        mode = self.switch.update(self.depth(pose)[0], NO_TRACKING_LOSS, self.wp.is_goal)
        self.modes_used[mode.value] += 1
        return mode, self.wp

    def depth(self, pose: Pose2D) -> tuple[float, float]:
        """:meth:`FlatWorld.depth_stats` at ``pose`` (the last pose's are kept: a reward and the next step's
        switching read the same view)."""
        if self._depth is None or self._depth[0] is not pose:
            self._depth = (pose, self.world.depth_stats(pose, self.policy.far))
        return self._depth[1]

    def texture(self, pose: Pose2D) -> np.ndarray:
        """:meth:`FlatWorld.texture` at ``pose`` (the last pose's are kept)."""
        if self._texture is None or self._texture[0] is not pose:
            self._texture = (pose, self.world.texture(pose, self.policy.observation.scan))
        return self._texture[1]

    @property
    def lost(self) -> bool:
        """The track is lost: the last ``lost_steps`` views had too little texture (never with lost_share 0)."""
        return self.lost_share > 0 and self.sparse >= self.lost_steps

    def inputs(self, mode: Mode, wp: Waypoint, pose: Pose2D | None = None) -> dict | None:
        """The inputs of ``mode`` at ``pose`` (default: the current one) towards ``wp``; None for a mode that
        reads images (the flat world renders none)."""
        cfg, obs, pose = self.policy, self.policy.observation, pose or self.pose
        if not obs.scan.used_by(mode):
            return None
        scan = self.world.scan(pose, obs.scan)
        rays = self.world.rays(pose, obs.map_rays) if obs.map_rays.used_by(mode) else None
        texture = self.texture(pose) if obs.scan.texture else None
        d, a = relative_distance_angle(pose.x, pose.y, pose.yaw, float(wp.xy[0]), float(wp.xy[1]))
        return mode_inputs(mode, None, None, None, (d, a), cfg.far, obs, rays, scan, texture)

    def advance(self, action: Action) -> tuple[bool, bool]:
        """Take ``action``: (hit an obstacle, the held waypoint ended: reached within D_wp or held k steps)."""
        new, hit = self.world.step(self.pose, action)
        self.path_m += math.hypot(new.x - self.pose.x, new.y - self.pose.y)
        self.pose, self.held, self.steps = new, self.held + 1, self.steps + 1
        if self.lost_share > 0:
            self.sparse = self.sparse + 1 if float(self.texture(new).mean()) < self.lost_share else 0
        d_wp = math.hypot(new.x - self.wp.xy[0], new.y - self.wp.xy[1])
        ended = d_wp < self.policy.rewards.d_wp or self.held >= self.policy.k
        if ended:
            self.wp = None
        return hit, ended

    def row(self, outcome: str) -> dict:
        return {"outcome": outcome, "steps": self.steps, "path_m": round(self.path_m, 3), "mode_steps": self.modes_used}

    def run(
        self,
        nets: dict[Mode, ModeNetwork] | None,
        max_steps: int,
        noise: float,
        rng: np.random.Generator,
        success_m: float,
        trace: list | None = None,
        shield: ActionShield | None = None,
        labels: bool = True,
    ) -> tuple[list[tuple[Mode, dict, int]], dict]:
        """Drive until success, collision or ``max_steps``: the experts when ``nets`` is None (with ``noise``),
        else the networks (most likely action) of the modes they hold and the experts of the others (modes
        that read images, which the flat world cannot render). Returns (mode, inputs, label index) per
        labelled frame and the outcome row; ``trace`` gets (pose, mode, action, expert label) per step;
        ``shield`` checks the networks' actions against the seen map, as the loop's against its nav map;
        ``labels`` False: the experts label only the steps they drive (an evaluation: no frames kept)."""
        self.reset()
        frames: list[tuple[Mode, dict, int]] = []
        while True:
            if self.at_goal(success_m):
                return frames, self.row("success")
            if self.steps == max_steps:
                return frames, self.row("timeout")
            pose = self.pose
            mode, wp = self.perceive()
            actions = self.policy.actions(mode)
            driven = nets is not None and mode in nets
            label = self.label(mode, pose, wp) if labels or not driven else None
            x = self.inputs(mode, wp)
            if x is not None and label in actions and labels:
                frames.append((mode, x, actions.index(label)))
            if not driven:
                action = label
                if noise and nets is None and rng.random() < noise:
                    free = [b for b in actions if not self.world.step(pose, b)[1]]
                    action = free[int(rng.integers(len(free)))] if free else label
            else:
                with torch.no_grad():
                    logits, _ = nets[mode](batch([x]))
                ranked = [actions[int(i)] for i in torch.argsort(logits[0], descending=True)]
                action = ranked[0]
                if shield is not None:
                    g = self.world.grid
                    action = shield.choose(
                        NavMapView(self.world.seen, g.origin, g.resolution), (pose.x, pose.y, pose.yaw), ranked
                    )
            if trace is not None:
                trace.append((pose, mode, action, label))
            hit, _ = self.advance(action)
            if hit:
                return frames, self.row("collision")
            if self.lost:
                return frames, self.row("tracking_failure")


def drive_job(
    dataset_dir: str,
    policy_json: dict,
    expert_json: dict,
    flat_json: dict,
    picks: list[tuple[int, int]],
    weights: dict[str, dict] | None,
    seed: int,
) -> dict:
    """Drive the ``(scene index, episode index)`` picks (the experts when ``weights`` is None, else the networks
    they hold); returns the labelled frames by mode and one outcome row per episode."""
    torch.set_num_threads(1)
    dataset = read_dataset_config(dataset_dir)
    policy = PolicyConfig.model_validate(policy_json)
    expert = SafeExpertConfig.model_validate(expert_json)
    flat = FlatConfig.model_validate(flat_json)
    nets = None
    if weights is not None:
        nets = {}
        for name, sd in weights.items():
            nets[Mode(name)] = policy.make_network(Mode(name))
            nets[Mode(name)].load_state_dict(sd)
            nets[Mode(name)].eval()
    frames: dict[str, list] = {}
    rows = []
    worlds: dict[int, FlatWorld] = {}  # one per scene: each episode starts by clearing its seen map
    for k, (scene, episode) in enumerate(picks):
        spec, grid, eps = flat_scene(dataset, scene, flat.episodes_per_scene)
        ep = eps[episode % len(eps)]
        if scene not in worlds:
            worlds[scene] = FlatWorld(spec, dataset.robot, grid)
        world = worlds[scene]
        start = Pose2D(float(ep.start_position[0]), float(ep.start_position[1]), float(ep.start_yaw))
        run = FlatEpisode(world, policy, expert, start, ep.goal.position, flat)
        rng = np.random.default_rng([seed, scene, episode, k])
        got, row = run.run(
            nets, flat.max_steps, flat.expert_noise if nets is None else 0.0, rng, dataset.episodes.goal_radius
        )
        tag = f"{scene}:{episode}"
        for mode, x, label in got:
            frames.setdefault(mode.value, []).append((tag, x, label))
        rows.append({"scene": scene, "episode": episode, "geodesic": ep.info.geodesic_distance, **row})
    return {"frames": frames, "rows": rows}


def round_picks(flat: FlatConfig, seed: int, r: int) -> list[tuple[int, int]]:
    """The (scene, episode) pairs round ``r`` drives: drawn without replacement from all of them, per round."""
    rng = np.random.default_rng([seed, r, 11])
    total = flat.scenes * flat.episodes_per_scene
    flat_ids = rng.choice(total, size=min(flat.episodes_per_round, total), replace=False)
    return sorted((int(i) // flat.episodes_per_scene, int(i) % flat.episodes_per_scene) for i in flat_ids)


def drive_round(
    dataset_dir: str,
    policy: PolicyConfig,
    expert: SafeExpertConfig,
    flat: FlatConfig,
    picks: list[tuple[int, int]],
    weights: dict[str, dict] | None,
    seed: int,
    workers_lock: str | None = None,
) -> dict:
    """Drive a round's picks on ``flat.workers`` processes, a scene's episodes in one job (its scene is
    generated once); returns the frames by mode and the rows in the picks' order."""
    from toolkit.parallel import run_jobs
    from toolkit.progress import progress

    by_scene: dict[int, list[tuple[int, int]]] = {}
    for p in picks:
        by_scene.setdefault(p[0], []).append(p)
    args = (policy.model_dump(mode="json"), expert.model_dump(mode="json"), flat.model_dump(mode="json"))
    jobs = [(dataset_dir, *args, ps, weights, seed) for ps in by_scene.values()]
    out: dict = {"frames": {}, "rows": []}
    driver = "the experts" if weights is None else "the learner"
    with progress() as bar:
        task = bar.add_task(f"flat round: {driver} driving {len(picks)} episodes", total=len(picks))

        def done(result: dict) -> None:
            for mode, items in result["frames"].items():
                out["frames"].setdefault(mode, []).extend(items)
            out["rows"].extend(result["rows"])
            bar.advance(task, len(result["rows"]))

        run_jobs(drive_job, jobs, done, workers=flat.workers, workers_lock=workers_lock)
    return out


def save_round(path: Path, frames: dict[str, list]) -> None:
    """A round's frames as one .npz (per mode: each input stacked, labels, episode tags), written atomically."""
    import io

    from toolkit.io import atomic_write_bytes

    arrays = {}
    for mode, items in frames.items():
        arrays[f"{mode}/tags"] = np.array([t for t, _, _ in items])
        arrays[f"{mode}/labels"] = np.array([y for _, _, y in items], np.int64)
        for name in items[0][1]:
            arrays[f"{mode}/x/{name}"] = np.stack([x[name] for _, x, _ in items])
    buf = io.BytesIO()
    np.savez_compressed(buf, **arrays)
    atomic_write_bytes(path, buf.getvalue())


def load_examples(paths: list[Path], modes: tuple[Mode, ...], val_fraction: float, seed: int) -> dict:
    """The frames of the rounds in ``paths`` as ``{"train": {mode: ModeExamples}, "val": ...}``, episodes held
    out whole (a tag drawn into validation stays there in every round)."""
    from toolkit.record.mode_frames import ModeExamples

    out = {"train": {m: ModeExamples() for m in modes}, "val": {m: ModeExamples() for m in modes}}
    for path in paths:
        with np.load(path) as z:
            for mode in modes:
                if f"{mode.value}/labels" not in z:
                    continue
                tags, labels = z[f"{mode.value}/tags"], z[f"{mode.value}/labels"]
                names = [k.split("/", 2)[2] for k in z.files if k.startswith(f"{mode.value}/x/")]
                xs = {n: z[f"{mode.value}/x/{n}"] for n in names}
                for i, tag in enumerate(tags):
                    held = np.random.default_rng([seed, *map(int, str(tag).split(":"))]).random() < val_fraction
                    out["val" if held else "train"][mode].add({n: xs[n][i] for n in names}, int(labels[i]))
    return out


def round_summary(rows: list[dict]) -> dict:
    """Outcome rates of a round's episodes (the driver's learning curve in the flat world)."""
    n = len(rows)
    rate = {k: round(sum(r["outcome"] == k for r in rows) / n, 4) if n else 0.0 for k in OUTCOMES}
    return {"episodes": n, **{f"{k}_rate": v for k, v in rate.items()}, "steps": int(sum(r["steps"] for r in rows))}
