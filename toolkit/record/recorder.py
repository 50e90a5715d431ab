"""``safenav record datasets/<name>.yaml``: recorded episode datasets, in parallel and resumable.

A driver (``oracle``, ``expert`` (the Safe expert), ``random``, ``dwa`` or a ``policy`` checkpoint) runs
through the navigation loop over a split of a generated dataset; every frame is written by
:class:`EpisodeWriter`. Work is split into jobs of up to ``episodes_per_job`` episodes of one scene
(one renderer per job), run by ``workers`` local processes or, with ``executor: ray``, as Ray tasks on a
cluster (the same function).

Resumable: finished episodes (their folder exists) are skipped, partial ones (hidden temporary
folders) are deleted and redone; ``manifest.json`` (config, version, commit, per-file SHA-256) and the
dataset card ``README.md`` are rewritten at the end from what is on disk. With ``labels: expert`` every
frame also carries each mode expert's action and the switching's mode (:mod:`toolkit.experts.labels`),
whatever the driver: the data behaviour cloning and DAgger learn from.
"""

from __future__ import annotations

import shutil
import time
from pathlib import Path

from pydantic import Field, model_validator

from toolkit.config import SafeName, StrictModel
from toolkit.episodes.dataset import check_scenes, load_split
from toolkit.episodes.near_starts import NearStartsConfig
from toolkit.errors import ConfigError
from toolkit.io import confined
from toolkit.parallel import run_jobs
from toolkit.planners import PLANNER_PATTERN
from toolkit.planning.dwa import DWAConfig
from toolkit.planning.stack import StackConfig
from toolkit.progress import progress
from toolkit.runlock import run_lock
from toolkit.sim.env import EnvConfig


class RecordConfig(StrictModel):
    """What to record, with which driver, and how to run it."""

    name: SafeName
    dataset: str = Field(description="a generated dataset (safenav generate)")
    split: str = "test"
    max_episodes: int | None = Field(None, ge=1, description="the first N episodes of the split")
    episodes_per_scene: int | None = Field(
        None, ge=1, description="the first N episodes of each scene (before max_episodes): every apartment is seen"
    )
    skip_per_scene: int = Field(
        0,
        ge=0,
        description="leave out the first N episodes of each scene (before episodes_per_scene): a second recording "
        "of the same apartments on episodes the first did not use",
    )
    episode_ids: list[str] | None = Field(None, description="only these episodes of the split (e.g. a DAgger round)")
    scenes: list[str] | None = Field(None, description="only the episodes of these apartments of the split")
    near_obstacle_starts: NearStartsConfig | None = Field(
        None,
        description="start each episode next to an obstacle, facing it (ids get '-near'): the states where "
        "collision avoidance acts (toolkit.episodes.near_starts)",
    )
    output_dir: str = Field(description="the recorded dataset's folder")
    planner: str = Field("oracle", pattern=PLANNER_PATTERN, description="the driver")
    labels: str = Field(
        "none",
        pattern="^(none|expert)$",
        description="expert: each mode expert's action and the switching's mode per frame (needs trackability maps)",
    )
    checkpoint: str | None = Field(None, description="driver 'policy': a policy.pt of safenav train")
    deterministic: bool = True
    seed: int = Field(0, description="random driver / policy sampling seed")
    driver_noise: float = Field(
        0.0,
        ge=0.0,
        le=1.0,
        description="probability that a frame's action is replaced by a random forward / left / right (DART): "
        "the recording visits the states just off the driver's route (mode column 'noise' there)",
    )
    driver_noise_free: bool = Field(
        True,
        description="draw the noise among the actions that do not collide (the simulator's obstacles; where all "
        "collide the driver acts); false: any action, so that noise ends an episode on a wall (session 10's "
        "record-labels recording: 13 of its first 26 episodes)",
    )
    slam: bool = Field(True, description="run Nav-SLAM (pose, tracking state); false: ground-truth pose + proxy")
    rerun: bool = Field(False, description="also write episode.rrd for `safenav view`")
    workers: int = Field(2, ge=1, le=256, description="local worker processes")
    executor: str = Field("local", pattern="^(local|ray)$")
    ray_address: str | None = Field(None, description="executor ray: cluster address (None: start a local Ray)")
    episodes_per_job: int = Field(4, ge=1)
    env: EnvConfig = EnvConfig()
    stack: StackConfig = StackConfig()
    dwa: DWAConfig = DWAConfig()
    expert: dict = Field(default_factory=dict, description="driver / labels 'expert': SafeExpertConfig settings")
    view: dict = Field(default_factory=dict, description="driver 'view': ViewPlannerConfig settings")

    @model_validator(mode="after")
    def _noise_needs_discrete_actions(self) -> RecordConfig:
        if self.driver_noise > 0 and self.planner == "dwa":
            raise ValueError("driver_noise draws discrete actions; the dwa driver commands velocities: set it to 0")
        return self


def prepared(cfg: RecordConfig) -> RecordConfig:
    from toolkit.planners import with_action_mode

    cfg = with_action_mode(cfg)
    pose = "slam" if cfg.slam else "ground_truth"
    return cfg.model_copy(update={"stack": cfg.stack.model_copy(update={"pose": pose})})


def record_job(cfg_json: dict, scene_path: str, episodes_json: list[dict], out: str) -> list[dict]:
    """Record some episodes of one scene (runs in a worker process or a Ray task)."""
    import torch

    from toolkit.episodes.episode import PointNavEpisode
    from toolkit.planners import make_planner
    from toolkit.planning.loop import run_episode
    from toolkit.record.episode_writer import EpisodeWriter
    from toolkit.scenes.spec import SceneSpec
    from toolkit.sim.env import make_env
    from toolkit.slam.camera import PinholeCamera

    torch.set_num_threads(1)
    cfg = RecordConfig.model_validate(cfg_json)
    episodes = [PointNavEpisode.model_validate(e) for e in episodes_json]
    env = make_env(SceneSpec.load(scene_path), episodes, config=cfg.env)
    planner = make_planner(cfg, env)
    if cfg.driver_noise > 0:
        from toolkit.planning.noise import NoisyDriver

        planner = NoisyDriver(planner, cfg.driver_noise, cfg.seed, env, collision_free=cfg.driver_noise_free)
    labeler = None
    if cfg.labels == "expert":
        from toolkit.experts.labels import DriverLabels, ExpertLabeler, LabelDriver
        from toolkit.experts.safe import SafeExpertConfig

        driver = getattr(planner, "inner", planner)  # under driver noise the driver still labels every frame
        if isinstance(driver, LabelDriver):  # it labels with the same expert settings (cfg.expert)
            labeler = DriverLabels(driver)
        else:
            labeler = ExpertLabeler(env, cfg.dataset, SafeExpertConfig.model_validate(cfg.expert))
    camera = PinholeCamera.from_config(cfg.env.robot.camera)
    results = []
    for i, ep in enumerate(episodes):
        t0 = time.perf_counter()
        writer = EpisodeWriter(
            Path(out) / "episodes", ep, camera, cfg.env.robot.camera.far, cfg.slam, cfg.rerun, labeler
        )
        outcome = run_episode(env, i, planner, cfg.stack, observer=writer)
        writer.finish(outcome)
        results.append({"episode_id": ep.episode_id, "frames": len(writer.rows), "seconds": time.perf_counter() - t0})
    env.close()
    return results


def _jobs(cfg: RecordConfig, out: Path) -> tuple[list[tuple[str, list]], int]:
    from toolkit.episodes.episode import group_by_scene
    from toolkit.record.episode_writer import temporary_folder

    episodes, scenes = load_split(cfg.dataset, cfg.split)
    if cfg.episode_ids is not None:
        wanted = set(cfg.episode_ids)
        missing = wanted - {e.episode_id for e in episodes}
        if missing:
            raise ConfigError(f"episode_ids {sorted(missing)[:5]} are not in split '{cfg.split}' of {cfg.dataset}")
        episodes = [e for e in episodes if e.episode_id in wanted]
    if cfg.scenes is not None:
        check_scenes(cfg.scenes, scenes, cfg.split, cfg.dataset)
        episodes = [e for e in episodes if e.scene_id in set(cfg.scenes)]
    if cfg.skip_per_scene or cfg.episodes_per_scene:
        end = cfg.skip_per_scene + cfg.episodes_per_scene if cfg.episodes_per_scene else None
        episodes = [e for eps in group_by_scene(episodes).values() for e in eps[cfg.skip_per_scene : end]]
    episodes = episodes[: cfg.max_episodes] if cfg.max_episodes else episodes
    if cfg.near_obstacle_starts is not None:
        episodes = _moved_near_obstacles(cfg, episodes, scenes)
    ep_dir = out / "episodes"
    ep_dir.mkdir(parents=True, exist_ok=True)
    done = 0
    jobs = []
    # enough jobs to keep every worker busy, at most episodes_per_job (one renderer start each)
    per_job = max(1, min(cfg.episodes_per_job, -(-len(episodes) // cfg.workers)))
    for scene_id, eps in group_by_scene(episodes).items():
        todo = []
        for e in eps:
            if (confined(ep_dir, e.episode_id) / "episode.json").is_file():
                done += 1
                continue
            tmp = temporary_folder(ep_dir, e.episode_id)
            if tmp.exists():  # killed mid-episode: redo it
                shutil.rmtree(tmp)
            todo.append(e)
        for k in range(0, len(todo), per_job):
            jobs.append((str(scenes[scene_id]), [e.model_dump(mode="json") for e in todo[k : k + per_job]]))
    return jobs, done


def _moved_near_obstacles(cfg: RecordConfig, episodes: list, scenes: dict[str, Path]) -> list:
    from toolkit.episodes.episode import group_by_scene
    from toolkit.episodes.near_starts import near_obstacle_episodes
    from toolkit.scenes.occupancy import OccupancyGrid

    moved = []
    for scene_id, eps in group_by_scene(episodes).items():
        grid = OccupancyGrid.load(Path(scenes[scene_id]).parent / "gt_map")
        moved += near_obstacle_episodes(grid, eps, cfg.near_obstacle_starts, cfg.env.robot.radius, cfg.seed)
    return moved


def record(cfg: RecordConfig, out: str | Path | None = None) -> dict:
    """Record (or finish recording) a dataset; returns a summary with the frame rate."""
    cfg = prepared(cfg)
    if cfg.planner == "policy" and not cfg.checkpoint:
        raise ConfigError("planner 'policy' needs checkpoint: <policy.pt> (train one with: safenav train CONFIG)")
    out = Path(out or cfg.output_dir)
    with run_lock(out, "record") as workers_lock:
        return _record(cfg, out, workers_lock)


def _record(cfg: RecordConfig, out: Path, workers_lock: Path) -> dict:
    jobs, skipped = _jobs(cfg, out)
    total = sum(len(eps) for _, eps in jobs)
    frames, t0 = 0, time.perf_counter()
    with progress() as bar:
        task = bar.add_task(f"record {cfg.name}", total=total)

        def on_done(results: list[dict]) -> None:
            nonlocal frames
            frames += sum(r["frames"] for r in results)
            rate = frames / max(time.perf_counter() - t0, 1e-9)
            bar.update(task, advance=len(results), description=f"record {cfg.name} ({rate:.1f} frames/s)")

        cfg_json = cfg.model_dump(mode="json")
        args = [(cfg_json, scene, eps, str(out)) for scene, eps in jobs]
        run_jobs(record_job, args, on_done, cfg.workers, cfg.executor, cfg.ray_address, workers_lock)
    seconds = time.perf_counter() - t0
    from toolkit.record.manifest import write_card, write_manifest

    manifest = write_manifest(out, cfg, {"seconds": round(seconds, 2), "frames_recorded": frames})
    write_card(out, manifest)
    return {
        "dataset": str(out),
        "episodes": len(manifest["episodes"]),
        "recorded_now": total,
        "skipped_done": skipped,
        "frames_now": frames,
        "frames_per_s": round(frames / seconds, 2) if frames else 0.0,
    }
