"""``safenav navigate CONFIG``: run a local planner through the navigation loop over a dataset split."""

from __future__ import annotations

from dataclasses import asdict
from pathlib import Path
from typing import Any

from pydantic import Field

from toolkit.config import StrictModel
from toolkit.episodes.dataset import load_split
from toolkit.episodes.episode import group_by_scene
from toolkit.io import atomic_write_text, json_text
from toolkit.planners import PLANNER_PATTERN, make_planner, with_action_mode
from toolkit.planning.dwa import DWAConfig
from toolkit.planning.loop import EpisodeOutcome, run_episode
from toolkit.planning.shield import ShieldConfig
from toolkit.planning.stack import StackConfig
from toolkit.progress import progress
from toolkit.scenes.spec import SceneSpec
from toolkit.sim.env import EnvConfig, make_env


class NavigateConfig(StrictModel):
    """One evaluation-style run of a local planner over the episodes of a dataset split."""

    dataset: str = Field(description="a generated dataset folder (safenav generate)")
    split: str = "test"
    max_episodes: int | None = Field(None, ge=1)
    planner: str = Field("dwa", pattern=PLANNER_PATTERN)
    checkpoint: str | None = Field(None, description="planner 'policy': a checkpoint of safenav train")
    deterministic: bool = Field(True, description="planner 'policy': take the most likely action")
    seed: int = Field(0, description="planner 'policy' with deterministic: false: action sampling seed")
    out_dir: str = "out/navigate"
    record: bool = Field(False, description="also write every frame (recorded-dataset layout) to out_dir/episodes/")
    rerun: bool = Field(False, description="with record: also an episode.rrd per episode (safenav view)")
    env: EnvConfig = EnvConfig()
    stack: StackConfig = StackConfig()
    dwa: DWAConfig = DWAConfig()
    expert: dict[str, Any] = Field(
        default_factory=dict, description="planner 'expert': SafeExpertConfig settings (docs/planning.md)"
    )
    view: dict[str, Any] = Field(
        default_factory=dict, description="planner 'view': ViewPlannerConfig settings (docs/planning.md)"
    )
    shield: ShieldConfig = Field(
        ShieldConfig(),
        description="discrete planners (not dwa): replace actions that would hit the nav map's obstacles "
        "(docs/configs.md, methods[].shield)",
    )


def summarize(outcomes: list[EpisodeOutcome]) -> dict:
    """SR, SPL, CR, TFR and throughput of a list of episodes (the paper's "Evaluation metrics")."""
    n = max(len(outcomes), 1)
    return {
        "episodes": len(outcomes),
        "success_rate": round(sum(o.success for o in outcomes) / n, 4),
        "spl": round(sum(o.spl for o in outcomes) / n, 4),
        "collision_rate": round(sum(o.outcome == "collision" for o in outcomes) / n, 4),
        "tracking_failure_rate": round(sum(o.outcome == "tracking_failure" for o in outcomes) / n, 4),
        "steps_per_s": round(sum(o.steps for o in outcomes) / max(sum(o.seconds for o in outcomes), 1e-9), 2),
    }


def _writer(cfg: NavigateConfig, out: Path, episode):
    from toolkit.record.episode_writer import EpisodeWriter
    from toolkit.slam.camera import PinholeCamera

    cam = cfg.env.robot.camera
    return EpisodeWriter(
        out / "episodes", episode, PinholeCamera.from_config(cam), cam.far, cfg.stack.pose == "slam", cfg.rerun
    )


def navigate(cfg: NavigateConfig) -> dict:
    cfg = with_action_mode(cfg)
    episodes, scenes = load_split(cfg.dataset, cfg.split)
    episodes = episodes[: cfg.max_episodes] if cfg.max_episodes else episodes
    out = Path(cfg.out_dir)
    out.mkdir(parents=True, exist_ok=True)
    outcomes: list[EpisodeOutcome] = []
    with progress() as bar:
        task = bar.add_task(f"navigate ({cfg.planner}, {cfg.stack.pose})", total=len(episodes))
        for scene_id, eps in group_by_scene(episodes).items():
            env = make_env(SceneSpec.load(scenes[scene_id]), eps, config=cfg.env)
            planner = make_planner(cfg, env)
            for i, ep in enumerate(eps):
                writer = _writer(cfg, out, ep) if cfg.record else None
                outcome = run_episode(env, i, planner, cfg.stack, observer=writer)
                if writer is not None:
                    writer.finish(outcome)
                outcomes.append(outcome)
                bar.advance(task)
            env.close()
    summary = {"planner": cfg.planner, "pose": cfg.stack.pose, **summarize(outcomes)}
    atomic_write_text(out / "episodes.jsonl", "".join(json_text(asdict(o), sort_keys=True) + "\n" for o in outcomes))
    atomic_write_text(out / "summary.json", json_text(summary, indent=1, sort_keys=True) + "\n")
    return summary
