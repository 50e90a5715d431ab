"""``safenav curves``: learning curves of training runs, each kept checkpoint evaluated on a split's episodes.

A curves config names runs (``safenav train`` runs whose flat phases kept checkpoints, ``flat.checkpoint_steps``)
and the split to judge them on. Every checkpoint in ``<run>/checkpoints/`` drives every episode of the split
(its apartments and episodes as ``safenav generate`` wrote them) in the flat simulator, most likely action, the
modes that read images by their experts; the outcomes against the run's environment steps and wall time when
the checkpoint was kept (its meta) are the curves: ``curves.json`` (each point with its outcomes per episode,
so that two runs compare paired), ``curves.md`` (the last point of each run at the common budget, Wilson
intervals, paired McNemar tests against the first run) and ``curves.png``.

Each point is kept in ``<results>/<name>/parts/`` under its checkpoint's digest: a rerun evaluates only new or
changed checkpoints.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from pydantic import Field

from toolkit.config import StrictModel, safe_name_from
from toolkit.errors import ConfigError, DataError
from toolkit.io import atomic_write_bytes, atomic_write_text, confined, json_text
from toolkit.metrics.navigation import mcnemar_exact, wilson_interval
from toolkit.rl.imitation import FlatConfig

OUTCOMES = ("success", "collision", "tracking_failure", "timeout")


class CurveRun(StrictModel):
    """One training run on the curves."""

    label: str = Field(min_length=1, max_length=80, description="its name in the table and the legend")
    run: str = Field(description="the run folder (runs/<name>) whose checkpoints/ are evaluated")
    config: str | None = Field(None, description="the training config that makes the run (named in the errors)")
    compare: bool = Field(True, description="in curves.md's table at the common budget (false: on the curves only)")


class CurvesConfig(StrictModel):
    """What ``safenav curves`` evaluates, on which episodes, in which flat world."""

    name: str = Field(pattern=r"^[A-Za-z0-9][A-Za-z0-9_.\-]{0,127}$", description="the results folder's name")
    dataset: str = Field("data/pointnav-safenav", description="a generated dataset (safenav generate)")
    split: str = Field("val", pattern="^(train|val|test)$", description="whose apartments and episodes")
    runs: list[CurveRun] = Field(min_length=1)
    max_steps: int = Field(500, ge=1, le=100_000, description="steps before an episode times out")
    world: FlatConfig = Field(
        FlatConfig(),
        description="the flat world's settings an episode reads: waypoints, expert_knowledge, lost_share, lost_steps "
        "(the rest is training's)",
    )
    workers: int = Field(2, ge=1, le=64, description="processes, a checkpoint each")
    results_dir: str = Field("evaluation/results")


_SPLITS: dict[tuple, list] = {}


def split_scenes(dataset_dir: str, split: str) -> list[tuple]:
    """(spec, ground-truth grid, episodes) of each apartment of a generated split (kept in this process)."""
    from toolkit.episodes.dataset import load_split
    from toolkit.scenes.occupancy import OccupancyGrid
    from toolkit.scenes.spec import SceneSpec

    key = (str(Path(dataset_dir).resolve()), split)
    if key not in _SPLITS:
        episodes, scenes = load_split(dataset_dir, split)
        if not episodes:
            raise DataError(f"{dataset_dir} has no '{split}' episodes; generate them with `safenav generate`")
        by_scene: dict[str, list] = {}
        for ep in episodes:
            by_scene.setdefault(ep.scene_id, []).append(ep)
        _SPLITS[key] = [
            (SceneSpec.load(scenes[s]), OccupancyGrid.load(Path(scenes[s]).parent / "gt_map"), eps)
            for s, eps in sorted(by_scene.items())
        ]
    return _SPLITS[key]


def evaluate_checkpoint(dataset_dir: str, split: str, checkpoint: str, world_json: dict, max_steps: int) -> dict:
    """Every episode of the split driven by the checkpoint's scan-reading modes in the flat world."""
    import torch

    from toolkit.experts.safe import SafeExpertConfig
    from toolkit.flat.dagger import FLAT_MODES, FlatEpisode, read_dataset_config
    from toolkit.flat.world import FlatWorld
    from toolkit.rl.planner import PolicyConfig, networks_from_checkpoint, read_checkpoint
    from toolkit.sim.kinematics import Pose2D

    torch.set_num_threads(1)
    dataset = read_dataset_config(dataset_dir)
    ck = read_checkpoint(checkpoint)
    policy = PolicyConfig.model_validate(ck["config"])
    nets = {
        m: n.float().eval()
        for m, n in networks_from_checkpoint(ck, policy).items()
        if m in FLAT_MODES and policy.observation.scan.used_by(m)
    }
    if not nets:
        raise ConfigError(
            f"{checkpoint} has no mode that reads the scan (policy.observation.scan): the flat world cannot drive "
            "its image networks; give runs of scan-reading policies (e.g. policies/curve-dagger.yaml)"
        )
    flat = FlatConfig.model_validate(world_json)
    expert = SafeExpertConfig.model_validate({"experts": {"normal": "search"}})
    episodes = []
    for spec, grid, eps in split_scenes(dataset_dir, split):
        world = FlatWorld(spec, dataset.robot, grid)
        for ep in eps:
            start = Pose2D(float(ep.start_position[0]), float(ep.start_position[1]), float(ep.start_yaw))
            run = FlatEpisode(world, policy, expert, start, ep.goal.position, flat)
            _, row = run.run(nets, max_steps, 0.0, np.random.default_rng(0), dataset.episodes.goal_radius, labels=False)
            geo = ep.info.geodesic_distance
            spl = geo / max(row["path_m"], geo) if row["outcome"] == "success" else 0.0
            episodes.append({"episode_id": ep.episode_id, "outcome": row["outcome"], "steps": row["steps"], "spl": spl})
    return {"checkpoint": checkpoint, "digest": ck["digest"], "meta": ck.get("meta", {}), "episodes": episodes}


def point_summary(point: dict) -> dict:
    """Rates (with Wilson intervals) and SPL of one evaluated checkpoint."""
    eps = point["episodes"]
    n = len(eps)
    out = {"env_steps": int(point["meta"].get("env_steps", 0)), "seconds": float(point["meta"].get("seconds", 0.0))}
    out["episodes"] = n
    for k in OUTCOMES:
        c = sum(e["outcome"] == k for e in eps)
        out[k] = round(c / n, 4)
        out[f"{k}_ci95"] = [round(v, 4) for v in wilson_interval(c, n)]
    out["spl"] = round(float(np.mean([e["spl"] for e in eps])), 4)
    return out


def run_checkpoints(run: CurveRun) -> list[Path]:
    """The run's kept checkpoints, in order of environment steps."""
    found = sorted(Path(run.run).glob("checkpoints/steps-*.pt"))
    if not found:
        make = f"`safenav train {run.config}`" if run.config else "`safenav train` on its config"
        raise DataError(
            f"run '{run.label}': {run.run}/checkpoints/ holds no steps-*.pt; train it with {make} and "
            "flat.checkpoint_steps > 0 in its flat phases"
        )
    return found


def curves(cfg: CurvesConfig) -> dict:
    """Evaluate what is not yet evaluated, then write curves.json, curves.md and curves.png."""
    from toolkit.parallel import run_jobs
    from toolkit.progress import progress
    from toolkit.rl.planner import read_checkpoint

    out = confined(cfg.results_dir, cfg.name)
    world = cfg.world.model_dump(mode="json")
    key = {"split": cfg.split, "world": world, "max_steps": cfg.max_steps}  # what a kept point was evaluated under
    plan: list[tuple[CurveRun, Path, Path]] = []
    for run in cfg.runs:
        for ck in run_checkpoints(run):
            part = confined(out / "parts" / safe_name_from(run.label), f"{ck.stem}.json")
            plan.append((run, ck, part))
    todo = []
    for _, ck, part in plan:
        cached = json.loads(part.read_text()) if part.is_file() else None
        if cached is None or cached.get("key") != key or cached["digest"] != read_checkpoint(ck)["digest"]:
            todo.append((cfg.dataset, cfg.split, str(ck), world, cfg.max_steps))
    parts = {str(ck): part for _, ck, part in plan}
    with progress() as bar:
        task = bar.add_task(f"curves: {len(todo)} checkpoints on {cfg.split}", total=len(todo))

        def done(point: dict) -> None:
            point["key"] = key
            atomic_write_text(parts[point["checkpoint"]], json_text(point) + "\n")
            bar.advance(task)

        run_jobs(evaluate_checkpoint, todo, done, workers=cfg.workers)
    result: dict = {"name": cfg.name, "dataset": cfg.dataset, "split": cfg.split, "world": world, "runs": []}
    for run in cfg.runs:
        points = [json.loads(part.read_text()) for r, _, part in plan if r is run]
        points.sort(key=lambda p: p["meta"].get("env_steps", 0))
        result["runs"].append(
            {
                "label": run.label,
                "run": run.run,
                "config": run.config,
                "compare": run.compare,
                "points": [{**point_summary(p), "checkpoint": p["checkpoint"], "kept_at": _kept_at(p)} for p in points],
                "outcomes": {p["checkpoint"]: [e["outcome"] for e in p["episodes"]] for p in points},
            }
        )
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(out / "curves.json", json_text(result, indent=1) + "\n")
    atomic_write_text(out / "curves.md", curves_table(result))
    plot_curves(result, out / "curves.png")
    return {"curves": str(out), "checkpoints": len(plan), "evaluated": len(todo)}


def _kept_at(point: dict) -> int:
    """The multiple of ``checkpoint_steps`` whose passing kept the checkpoint (``steps-<N>.pt``)."""
    return int(Path(point["checkpoint"]).stem.split("-")[-1])


def _at_budget(run: dict, budget: int) -> dict | None:
    """The run's checkpoint kept on passing ``budget`` environment steps."""
    return next((p for p in run["points"] if p["kept_at"] == budget), None)


def curves_table(result: dict) -> str:
    """The markdown table: each run's checkpoint kept on passing the largest step multiple that every run
    passed (all compared at the same frames), with paired McNemar tests of success against the first run's."""
    runs = [r for r in result["runs"] if r["compare"]] or result["runs"]
    common = set.intersection(*({p["kept_at"] for p in r["points"]} for r in runs))
    budget = max(common) if common else min(r["points"][-1]["kept_at"] for r in runs)
    lines = [
        f"# Learning curves: {result['name']} ({result['split']} split, flat world)",
        "",
        f"Each run's checkpoint kept on passing {budget:,} environment steps (the largest such point all runs have; "
        f"env steps: exactly when), every episode of the split; 95 % Wilson intervals; p: exact McNemar test of "
        f"success against '{runs[0]['label']}' on the same episodes.",
        "",
        "| run | env steps | hours | episodes | SR | CR | TFR | timeouts | SPL | p (SR) |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    first = runs[0]
    ref = _at_budget(first, budget)
    for run in runs:
        p = _at_budget(run, budget)
        if p is None:
            lines.append(f"| {run['label']} | no checkpoint kept at {budget:,} | | | | | | | | |")
            continue
        a = first["outcomes"][ref["checkpoint"]] if ref else None
        b = run["outcomes"][p["checkpoint"]]
        pv = "" if run is first or a is None else f"{_paired_p(a, b):.3g}"

        def rate(k: str, p=p) -> str:
            lo, hi = p[f"{k}_ci95"]
            return f"{p[k]:.2f} [{lo:.2f}, {hi:.2f}]"

        lines.append(
            f"| {run['label']} | {p['env_steps']:,} | {p['seconds'] / 3600:.2f} | {p['episodes']} | {rate('success')} "
            f"| {rate('collision')} | {rate('tracking_failure')} | {p['timeout']:.2f} | {p['spl']:.3f} | {pv} |"
        )
    return "\n".join(lines) + "\n"


def _paired_p(a: list[str], b: list[str]) -> float:
    if len(a) != len(b):
        raise DataError("two curve points were evaluated on different episodes; rerun `safenav curves`")
    only_a = sum(x == "success" and y != "success" for x, y in zip(a, b, strict=True))
    only_b = sum(y == "success" and x != "success" for x, y in zip(a, b, strict=True))
    return mcnemar_exact(only_a, only_b)


def plot_curves(result: dict, path: Path) -> None:
    """Success, collision and tracking-failure rates (Wilson bands) against environment steps and wall time."""
    import io

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    keys = ("success", "collision", "tracking_failure")
    fig, axes = plt.subplots(2, 3, figsize=(12, 6.4), sharey=True)
    for run in result["runs"]:
        pts = run["points"]
        for row, (x, xlabel) in enumerate(
            (
                (np.array([p["env_steps"] for p in pts]) / 1000, "environment steps (thousands)"),
                (np.array([p["seconds"] for p in pts]) / 60, "wall time on the training machine (min)"),
            )
        ):
            for ax, k in zip(axes[row], keys, strict=True):
                y = np.array([p[k] for p in pts])
                lo, hi = np.array([p[f"{k}_ci95"] for p in pts]).T
                (line,) = ax.plot(x, y, ".-", label=run["label"])
                ax.fill_between(x, lo, hi, color=line.get_color(), alpha=0.12)
                ax.set_xlabel(xlabel)
                ax.set_title(f"{k.replace('_', ' ')} rate ({result['split']})")
                ax.set_ylim(-0.02, 1.02)
    n = result["runs"][0]["points"][0]["episodes"] if result["runs"][0]["points"] else 0
    axes[0][0].legend(fontsize=8)
    title = f"{result['name']}: {n} {result['split']} episodes per point, flat world, 95 % Wilson bands"
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=90)
    plt.close(fig)
    atomic_write_bytes(path, buf.getvalue())
