"""Evaluation outputs: metrics, the paper-shaped tables, the per-episode CSV and the figures.

Metrics (paper "Evaluation metrics", computed against ground truth): success = the goal reached
within 0.2 m without a collision or a tracking failure; SPL (eq. 25) with l the geodesic distance on
the ground-truth map and p the path actually driven; CR and TFR = the shares of runs that ended in a
collision / a tracking failure. All are means over episodes x trials.
"""

from __future__ import annotations

import csv
import io
import json
import math
from collections import defaultdict
from pathlib import Path

import numpy as np

from toolkit.evaluation.compare import paired_comparison
from toolkit.evaluation.failures import failure_breakdown, failures_markdown
from toolkit.io import atomic_write_bytes, atomic_write_text, json_text
from toolkit.metrics.navigation import bootstrap_mean_interval, wilson_interval
from toolkit.rl.modes import SwitchConfig

TH_POINTS = SwitchConfig().th_points  # the paper's Th_points: what counts as a sparse view in the failure table
PRIVILEGED_PLANNERS = ("oracle", "expert", "labels")  # planners that read ground truth: upper bounds

MODE_COLORS = {  # BGR-free matplotlib colours, as in the paper's Figs. 9-13
    "normal": "tab:blue",
    "collision_avoidance": "tab:green",
    "tracking_failure_avoidance": "magenta",
    "": "tab:red",
}
CSV_FIELDS = [
    "method",
    "scene",
    "episode_id",
    "trial",
    "seed",
    "outcome",
    "success",
    "spl",
    "path_length",
    "geodesic_distance",
    "steps",
    "lost_frames",
    "ate_cm",
    "mode_steps",
    "last_mode",
    "pose_source",
]


def aggregate(rows: list[dict]) -> dict:
    """SR, SPL, CR, TFR, mean ATE, steps and mode shares of some runs."""
    n = len(rows)
    if n == 0:
        return {"runs": 0}
    modes: dict[str, int] = defaultdict(int)
    for r in rows:
        for k, v in r["mode_steps"].items():
            modes[k] += v
    total_mode = sum(modes.values())
    return {
        "runs": n,
        "success_rate": round(sum(r["success"] for r in rows) / n, 4),
        "spl": round(sum(r["spl"] for r in rows) / n, 4),
        "collision_rate": round(sum(r["outcome"] == "collision" for r in rows) / n, 4),
        "tracking_failure_rate": round(sum(r["outcome"] == "tracking_failure" for r in rows) / n, 4),
        "timeout_rate": round(sum(r["outcome"] == "timeout" for r in rows) / n, 4),
        "no_path_rate": round(sum(r["outcome"] == "no_path" for r in rows) / n, 4),
        "not_initialized_rate": round(sum(r["outcome"] == "not_initialized" for r in rows) / n, 4),
        "ate_cm": round(float(np.mean([r["ate_cm"] for r in rows])), 2),
        "steps": round(float(np.mean([r["steps"] for r in rows])), 1),
        "mode_share": {k: round(v / total_mode, 4) for k, v in sorted(modes.items())} if total_mode else {},
        "ci95": {
            **{
                key: [round(v, 4) for v in wilson_interval(sum(pred(r) for r in rows), n)]
                for key, pred in (
                    ("success_rate", lambda r: bool(r["success"])),
                    ("collision_rate", lambda r: r["outcome"] == "collision"),
                    ("tracking_failure_rate", lambda r: r["outcome"] == "tracking_failure"),
                )
            },
            **{  # not binomial: percentile bootstrap of the mean
                key: [round(v, 4) for v in bootstrap_mean_interval([r[key] for r in rows])] for key in ("spl", "ate_cm")
            },
        },
    }


def _table(header: list[str], body: list[list]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in body]
    return "\n".join(lines) + "\n"


def _f(x: float) -> str:
    return f"{x:.2f}"


def _ci(agg: dict, key: str) -> str:
    """A rate with its Wilson 95 % interval (aggregates written before intervals existed: the rate alone)."""
    lo_hi = agg.get("ci95", {}).get(key)
    return f"{agg[key]:.2f} [{lo_hi[0]:.2f}, {lo_hi[1]:.2f}]" if lo_hi else _f(agg[key])


def _resolution(runs: int, per_scene: int | None = None) -> str:
    """The note under a table: how many runs its figures rest on and what a rate of them can resolve."""
    where = f"{runs} runs per method" + (f", {per_scene} per scene" if per_scene else "")
    scene = f" (per scene +-{1 / math.sqrt(per_scene):.2f})" if per_scene else ""
    return f"{where}: a rate is resolved to about +-{1 / math.sqrt(max(runs, 1)):.2f}{scene}; [95 % CI].\n"


def markdown(cfg, results: dict, digests: dict) -> str:
    methods = results["methods"]
    scenes = results["scenes"]
    n_eps = results["episodes"]
    head = [
        f"# Evaluation `{cfg.name}`\n",
        f"Split `{cfg.split}` of `{cfg.dataset}`: {len(scenes)} scenes, {n_eps} episodes, {cfg.trials} trials each "
        f"(seeded start-heading offsets within +-{cfg.start_yaw_jitter_deg} deg, the same for every method). "
        f"Pose and tracking failure: {results['pose_source']}. Success = goal within 0.2 m with no collision and "
        "no tracking failure; SPL = eq. 25 with the ground-truth geodesic; CR / TFR = share of runs ending so.\n",
    ]
    if digests:
        head.append("Checkpoints: " + ", ".join(f"{k} `{v}`" for k, v in digests.items()) + ".\n")
    learning = [m.name for m in cfg.methods if m.learning]
    parts = head
    if learning:
        body = [
            [m, methods[m]["runs"], *(_ci(methods[m], k) for k in ("success_rate", "spl", "collision_rate"))]
            for m in learning
        ]
        parts += ["## Table 2: learning methods\n", _table(["Method", "runs", "SR", "SPL", "CR"], body)]
        parts.append(_resolution(max(methods[m]["runs"] for m in learning)))
    for k, (a, b) in enumerate(cfg.comparisons()):
        body = []
        for s in scenes + ["Total"]:
            row = [s]
            for m in (a, b):
                agg = methods[m] if s == "Total" else results["per_scene"][m][s]
                row += [_ci(agg, x) for x in ("success_rate", "spl", "collision_rate", "tracking_failure_rate")]
            body.append(row)
        hdr = ["Scene"] + [f"{m} {x}" for m in (a, b) for x in ("SR", "SPL", "CR", "TFR")]
        per_scene = min((results["per_scene"][a][s].get("runs", 0) for s in scenes), default=0)
        parts += [f"## Table {3 + k}: {a} vs {b} per scene\n", _table(hdr, body)]
        parts.append(_resolution(methods[a]["runs"], per_scene or None))
        cmp = next((c for c in results.get("comparisons", []) if (c["a"], c["b"]) == (a, b)), None)
        if cmp is not None:
            parts.append(
                f"Paired on the same {cmp['pairs']} runs (McNemar's exact test; SPL: paired bootstrap, "
                f"{b} - {a} = {cmp['spl']['mean_diff']:+.3f} [{cmp['spl']['ci95'][0]:+.3f}, "
                f"{cmp['spl']['ci95'][1]:+.3f}]):\n\n" + "\n".join(f"- {v}" for v in cmp["verdicts"]) + "\n"
            )
    privileged = {x.name for x in cfg.methods if x.planner in PRIVILEGED_PLANNERS}
    body = [
        [
            f"{m} (privileged)" if m in privileged else m,
            v["runs"],
            _ci(v, "success_rate"),
            _ci(v, "spl"),
            _ci(v, "collision_rate"),
            _ci(v, "tracking_failure_rate"),
            _f(v["timeout_rate"]),
            _f(v.get("no_path_rate", 0.0)),
            _ci(v, "ate_cm"),
            v["steps"],
            " ".join(f"{k[:2]}:{s:.2f}" for k, s in v["mode_share"].items()) or "-",
        ]
        for m, v in methods.items()
    ]
    hdr = [
        "Method",
        "runs",
        "SR [95 % CI]",
        "SPL [95 % CI]",
        "CR [95 % CI]",
        "TFR [95 % CI]",
        "timeout",
        "no path",
        "ATE cm [95 % CI]",
        "steps",
        "mode share",
    ]
    parts += ["## All methods\n", _table(hdr, body)]
    if results.get("failures"):
        parts.append(failures_markdown(results["failures"], TH_POINTS))
    if privileged:
        parts.append(
            "(privileged): reads the simulator's ground truth (pose, obstacles; the Safe expert also the "
            "scene's trackability map) - an upper bound, not a method the robot could run.\n"
        )
    parts.append(
        "Intervals: Wilson 95 % for the rates, percentile bootstrap (2000 resamples, seeded) for SPL and ATE, over the "
        "runs counted in `runs` (episodes x trials); with n runs a rate is resolved to about +-1/sqrt(n). Two methods "
        "are compared by the paired tests under each per-scene table, not by whether their intervals overlap.\n"
    )
    return "\n".join(parts)


def _bar_charts(results: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    methods, scenes = list(results["methods"]), results["scenes"]
    keys = [("success_rate", "SR"), ("spl", "SPL"), ("collision_rate", "CR"), ("tracking_failure_rate", "TFR")]
    fig, axes = plt.subplots(1, 4, figsize=(16, 3.5))
    x = np.arange(len(scenes))
    w = 0.8 / max(len(methods), 1)
    for ax, (k, title) in zip(axes, keys, strict=True):
        for i, m in enumerate(methods):
            aggs = [results["per_scene"][m][s] for s in scenes]
            vals = [a[k] for a in aggs]
            cis = [a.get("ci95", {}).get(k, [a[k], a[k]]) for a in aggs]  # Wilson / bootstrap 95 %
            lo, hi = np.array([c[0] for c in cis]), np.array([c[1] for c in cis])
            err = np.stack([np.asarray(vals) - lo, hi - np.asarray(vals)])
            ax.bar(x + i * w, vals, w, label=m, yerr=np.clip(err, 0, None), capsize=2, error_kw={"lw": 0.7})
        ax.set_xticks(x + w * (len(methods) - 1) / 2, scenes, rotation=30, fontsize=7)
        ax.set_ylim(0, 1)
        ax.set_title(f"{title} [95 % CI]")
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    _save(fig, path)


def _save(fig, path: Path) -> None:
    import matplotlib.pyplot as plt

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=100)
    plt.close(fig)
    atomic_write_bytes(path, buf.getvalue())


def _collision_geometry(cfg, scene_files: dict):
    """row -> where its collision's obstacle was (:class:`toolkit.evaluation.collisions.CollisionGeometry`),
    one per scene, built on first use."""
    from toolkit.evaluation.collisions import CollisionGeometry
    from toolkit.scenes.spec import SceneSpec

    per_scene: dict[str, CollisionGeometry] = {}

    def of_run(row: dict) -> dict:
        scene = row["scene"]
        if scene not in per_scene:
            path = Path(scene_files[scene])
            per_scene[scene] = CollisionGeometry(SceneSpec.load(path), _load_grid(path.parent), cfg.env.robot)
        return per_scene[scene].of_run(row)

    return of_run


def _load_grid(scene_dir: Path):
    from toolkit.scenes.occupancy import OccupancyGrid

    return OccupancyGrid.load(scene_dir / "gt_map")


def _draw_run(ax, grid, r: dict, title: str, zoom_m: float | None = None) -> None:
    """One run's path on the ground-truth map, coloured by mode, its start (black) and goal (gold); the
    point where a failed run ended is marked with a red cross. ``zoom_m``: show only the path's
    surroundings, this far around it (at least a square of 4 * zoom_m)."""
    ext = [grid.origin[0], grid.origin[0] + grid.shape[1] * grid.resolution]
    ext += [grid.origin[1], grid.origin[1] + grid.shape[0] * grid.resolution]
    ax.imshow(grid.occupied, origin="lower", extent=ext, cmap="Greys", vmin=0, vmax=1.5)
    xy = np.array(r["trajectory"])
    if len(xy) > 1:
        for k in range(len(xy) - 1):
            ax.plot(xy[k : k + 2, 0], xy[k : k + 2, 1], color=MODE_COLORS.get(r["modes"][k], "tab:red"), lw=2)
        ax.plot(*xy[0], "ko", ms=5)
        if r["outcome"] != "success":
            ax.plot(*xy[-1], "x", color="red", ms=10, mew=2.5)
    ax.plot(*r["goal"], "*", color="gold", ms=12, mec="k")
    if zoom_m is not None and len(xy):
        centre = (xy.min(0) + xy.max(0)) / 2
        half = max(float((xy.max(0) - xy.min(0)).max()) / 2 + zoom_m, 2 * zoom_m)
        ax.set_xlim(centre[0] - half, centre[0] + half)
        ax.set_ylim(centre[1] - half, centre[1] + half)
    ax.set_title(title, fontsize=9)
    ax.set_xticks([])
    ax.set_yticks([])


_MODE_LEGEND = "blue normal, green collision avoidance, magenta tracking-failure avoidance"


def _trajectory_figure(rows: list[dict], scene_dir: Path, episode_id: str, path: Path) -> None:
    """Every method's trial-0 path on the ground-truth map; a mode policy's path coloured by mode."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    grid = _load_grid(scene_dir)
    runs = [r for r in rows if r["episode_id"] == episode_id and r["trial"] == 0]
    fig, axes = plt.subplots(1, len(runs), figsize=(4 * len(runs), 4), squeeze=False)
    for ax, r in zip(axes[0], runs, strict=True):
        _draw_run(ax, grid, r, f"{r['method']}: {r['outcome']}")
    fig.suptitle(f"{episode_id} ({_MODE_LEGEND})", fontsize=9)
    fig.tight_layout()
    _save(fig, path)


def _failure_figures(rows: list[dict], scene_files: dict, figs: Path, per_method: int = 4) -> list[Path]:
    """One figure per failure reason (``failures_<reason>.png``): for each method that failed so, its
    ``per_method`` worst runs of that reason - those that ended earliest - on their apartment's map."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from toolkit.evaluation.failures import REASONS

    grids: dict[str, object] = {}
    written = []
    for reason in REASONS:
        failed = defaultdict(list)
        for r in rows:
            if r["outcome"] == reason:
                failed[r["method"]].append(r)
        if not failed:
            continue
        worst = {
            m: sorted(rs, key=lambda r: (r["steps"], r["episode_id"], r["trial"]))[:per_method]
            for m, rs in failed.items()
        }
        cols = max(len(rs) for rs in worst.values())
        fig, axes = plt.subplots(len(worst), cols, figsize=(3.6 * cols, 3.6 * len(worst)), squeeze=False)
        for row_axes, (method, runs) in zip(axes, worst.items(), strict=True):
            for k, ax in enumerate(row_axes):
                if k >= len(runs):
                    ax.axis("off")
                    continue
                r = runs[k]
                if r["scene"] not in grids:
                    grids[r["scene"]] = _load_grid(Path(scene_files[r["scene"]]).parent)
                last_mode = r["modes"][-1] if r["modes"] else "-"
                _draw_run(
                    ax,
                    grids[r["scene"]],
                    r,
                    f"{method}: {r['episode_id']} t{r['trial']}\nstep {r['steps']}, {last_mode}",
                    zoom_m=1.0,
                )
        fig.suptitle(
            f"{reason.replace('_', ' ')}: the earliest of each method's {sum(map(len, failed.values()))} runs "
            f"that ended so, 1 m around their paths (red x: where; {_MODE_LEGEND})",
            fontsize=9,
        )
        fig.tight_layout()
        path = figs / f"failures_{reason}.png"
        _save(fig, path)
        written.append(path)
    return written


def _with_last_timing(path: Path, timing: dict) -> dict:
    """This run's timing, and under ``last_run_with_episodes`` that of the last run that made any: a rerun that
    only rewrites the report must not lose what the evaluation took."""
    if timing.get("episodes_run_now"):
        return timing
    try:
        before = json.loads(path.read_text())
    except (OSError, ValueError):
        return timing
    last = before if before.get("episodes_run_now") else before.get("last_run_with_episodes")
    return {**timing, "last_run_with_episodes": last} if last else timing


def write_report(cfg, rows: list[dict], digests: dict, out: Path, scene_files: dict, timing: dict) -> dict:
    rows = sorted(
        rows, key=lambda r: ([m.name for m in cfg.methods].index(r["method"]), r["scene"], r["episode_id"], r["trial"])
    )
    scenes = sorted({r["scene"] for r in rows})
    by_method: dict[str, list] = defaultdict(list)
    for r in rows:
        by_method[r["method"]].append(r)
    results = {
        "name": cfg.name,
        "dataset": cfg.dataset,
        "split": cfg.split,
        "scenes": scenes,
        "episodes": len({r["episode_id"] for r in rows}),
        "trials": cfg.trials,
        "pose_source": rows[0]["pose_source"] if rows else "",
        "checkpoints": digests,
        "methods": {m.name: aggregate(by_method[m.name]) for m in cfg.methods},
        "per_scene": {
            m.name: {s: aggregate([r for r in by_method[m.name] if r["scene"] == s]) for s in scenes}
            for m in cfg.methods
        },
        "comparisons": [
            paired_comparison(rows, a, b) for a, b in cfg.comparisons() if by_method.get(a) and by_method.get(b)
        ],
        "failures": {
            m.name: failure_breakdown(by_method[m.name], TH_POINTS, _collision_geometry(cfg, scene_files))
            for m in cfg.methods
        },
        "config": cfg.model_dump(mode="json"),
    }
    results["config"].pop("workers")
    results["config"].pop("executor")
    atomic_write_text(out / "results.json", json_text(results, indent=1, sort_keys=True) + "\n")
    atomic_write_text(out / "results.md", markdown(cfg, results, digests))
    buf = io.StringIO()
    w = csv.DictWriter(buf, CSV_FIELDS, extrasaction="ignore")
    w.writeheader()
    for r in rows:
        last_mode = r["modes"][-1] if r.get("modes") else ""
        w.writerow({**r, "mode_steps": json.dumps(r["mode_steps"], sort_keys=True), "last_mode": last_mode})
    atomic_write_text(out / "episodes.csv", buf.getvalue())
    atomic_write_text(out / "timing.json", json_text(_with_last_timing(out / "timing.json", timing), indent=1) + "\n")
    figs = out / "figures"
    if scenes:
        _bar_charts(results, figs / "metrics_per_scene.png")
    chosen = sorted({(r["scene"], r["episode_id"]) for r in rows})[: cfg.figure_episodes]
    for scene, ep in chosen:
        _trajectory_figure(rows, Path(scene_files[scene]).parent, ep, figs / f"trajectories_{ep}.png")
    _failure_figures(rows, scene_files, figs)
    return results
