"""``safenav eval CONFIG --replay METHOD``: an evaluated method's runs driven again, recorded frame by frame.

An evaluation keeps per run its outcome, positions, modes and feature counts, not its frames. Replaying
its actions (:class:`toolkit.planning.replay.ReplayPlanner`) through the same episode (the trial's start
heading included), env and navigation stack renders the very frames the run saw and writes them as a
recorded dataset (docs/datasets.md): RGB-D, ground truth, the stack's estimate and tracking state per
frame, in TUM folders that ``safenav slam`` and ORB-SLAM3 read. Each replayed run is checked against its
row (outcome and step count): ``reproduced`` says whether the stack behaved as it did in the evaluation.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

from pydantic import Field

from toolkit.config import SafeName, StrictModel
from toolkit.errors import ConfigError, DataError
from toolkit.evaluation.config import EvalConfig
from toolkit.evaluation.run import jittered, part_path, split_scenes, trial_seed
from toolkit.io import atomic_write_text, confined, json_text


class ReplayRecord(StrictModel):
    """What a replay recorded (the manifest's config)."""

    name: SafeName
    seed: int = 0
    planner: str = Field(description="'replay of <method>'")
    dataset: str
    split: str
    slam: bool
    env: dict
    evaluation: dict = Field(description="the evaluation config whose runs were replayed")
    method: str
    trial: int
    episode_ids: list[str]


def evaluated_runs(cfg: EvalConfig, method: str, trial: int = 0) -> dict[str, dict]:
    """The rows of ``method`` in trial ``trial`` of an evaluation's parts, by episode id."""
    if method not in {m.name for m in cfg.methods}:
        raise ConfigError(f"--replay {method!r}: not a method of {cfg.name} ({', '.join(m.name for m in cfg.methods)})")
    out = confined(cfg.results_dir, cfg.name)
    by_scene, _ = split_scenes(cfg)
    runs: dict[str, dict] = {}
    for scene in by_scene:
        path = part_path(out, method, scene, trial)
        if not path.is_file():
            continue
        try:
            rows = json.loads(path.read_text())["rows"]
        except (OSError, ValueError, KeyError) as e:
            raise DataError(f"{path} is unreadable ({e}); rerun `safenav eval` to rewrite it") from e
        runs.update({r["episode_id"]: r for r in rows})
    if not runs:
        raise DataError(f"no evaluated runs of {method!r} (trial {trial}) under {out}/parts: run `safenav eval` first")
    return runs


def replay(cfg: EvalConfig, method: str, out: str | Path, episode_ids: list[str] | None = None, trial: int = 0) -> dict:
    """Replay ``method``'s runs of ``episode_ids`` (default: every run that did not succeed) into the
    recorded dataset ``out``; returns per episode the evaluated and the replayed outcome and steps."""
    from toolkit.planners import action_mode_of
    from toolkit.planning.loop import run_episode
    from toolkit.planning.replay import ReplayPlanner
    from toolkit.record.episode_writer import EpisodeWriter
    from toolkit.record.manifest import write_card, write_manifest
    from toolkit.scenes.spec import SceneSpec
    from toolkit.sim.env import make_env
    from toolkit.slam.camera import PinholeCamera

    runs = evaluated_runs(cfg, method, trial)
    if episode_ids is None:
        episode_ids = [e for e, r in runs.items() if not r["success"]]
    missing = [e for e in episode_ids if e not in runs]
    if missing:
        raise ConfigError(f"--episodes {missing[:5]}: no evaluated run of {method!r} in trial {trial}")
    m = next(x for x in cfg.methods if x.name == method)
    env_cfg = cfg.env.model_copy(update={"action_mode": action_mode_of(m)})
    camera = PinholeCamera.from_config(env_cfg.robot.camera)
    by_scene, scenes = split_scenes(cfg)
    out = Path(out)
    wanted, report, t0 = set(episode_ids), {}, time.perf_counter()
    far = env_cfg.robot.camera.far
    for scene, eps in by_scene.items():
        for base_ep in (e for e in eps if e.episode_id in wanted):
            ep = jittered(base_ep, trial_seed(cfg.seed, base_ep.episode_id, trial), cfg.start_yaw_jitter_deg)
            row = runs[ep.episode_id]
            # the run's own length: the replay ends where the evaluated run did, whatever the stack does now
            ep_env_cfg = env_cfg.model_copy(update={"max_episode_steps": max(int(row["steps"]), 1)})
            env = make_env(SceneSpec.load(scenes[scene]), [ep], config=ep_env_cfg)
            planner = ReplayPlanner(env, runs, action_mode_of(m))
            writer = EpisodeWriter(out / "episodes", ep, camera, far, cfg.stack.pose == "slam", False)
            last = {"tracking_failure": False}

            def observe(rec, writer=writer, last=last):
                writer(rec)
                last["tracking_failure"] = rec.perception.tracking_failure

            o = run_episode(env, 0, planner, cfg.stack_of(m), observer=observe)
            writer.finish(o)
            env.close()
            outcome = o.outcome
            if outcome == "timeout" and last["tracking_failure"]:  # the step limit came first at the last frame
                outcome = "tracking_failure"
            report[ep.episode_id] = {
                "evaluated": {"outcome": row["outcome"], "steps": row["steps"]},
                "replayed": {"outcome": outcome, "steps": o.steps, "lost_frames": o.lost_frames},
                "reproduced": outcome == row["outcome"] and o.steps == row["steps"],
            }
    record = ReplayRecord(
        name=f"{cfg.name}-replay",
        planner=f"replay of {method}",
        dataset=cfg.dataset,
        split=cfg.split,
        slam=cfg.stack.pose == "slam",
        env=env_cfg.model_dump(mode="json"),
        evaluation=cfg.model_dump(mode="json"),
        method=method,
        trial=trial,
        episode_ids=sorted(wanted),
    )
    manifest = write_manifest(out, record, {"seconds": round(time.perf_counter() - t0, 2)})
    write_card(out, manifest)
    summary = {"dataset": str(out), "method": method, "trial": trial, "episodes": report}
    atomic_write_text(out / "replay.json", json_text(summary, indent=1, sort_keys=True) + "\n")
    return summary
