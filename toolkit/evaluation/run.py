"""``safenav eval evaluation/<name>.yaml``: every method on the same episodes and trials, against ground truth.

Jobs are (method, scene, trial) with one renderer each, run on local workers or Ray; each writes its
rows to ``parts/<method>/<scene>_t<trial>.json`` atomically, with a key of what they depend on
(evaluation settings, method, checkpoint bytes), so a restarted evaluation skips finished jobs — and
reruns those whose method or checkpoint changed since. Trial ``k`` of an episode uses the seed
``hash(seed, episode, k)``: it draws the start-heading offset (the same for every method) and the
policies' action sampling. ``results.json`` depends only on the config, the episodes and the
checkpoints, so rerunning gives identical files; wall times are kept apart in ``timing.json``.
"""

from __future__ import annotations

import hashlib
import json
import math
import time
import zlib
from pathlib import Path
from types import SimpleNamespace

import numpy as np

from toolkit.config import safe_name_from
from toolkit.episodes.dataset import check_scenes, load_split
from toolkit.episodes.episode import PointNavEpisode, group_by_scene
from toolkit.errors import DataError
from toolkit.evaluation.config import EvalConfig, MethodConfig
from toolkit.geometry import yaw_to_quat_xyzw
from toolkit.io import atomic_write_text, confined, json_text, sha256_file
from toolkit.parallel import run_jobs
from toolkit.progress import progress
from toolkit.runlock import run_lock
from toolkit.sim import SIM_REVISION


def trial_seed(seed: int, episode_id: str, trial: int) -> int:
    return zlib.crc32(f"{seed}/{episode_id}/{trial}".encode()) & 0x7FFFFFFF


def jittered(ep: PointNavEpisode, seed: int, max_deg: float) -> PointNavEpisode:
    """The episode with its start heading turned by a seeded offset in [-max_deg, max_deg]."""
    if max_deg == 0:
        return ep
    offset = math.radians(np.random.default_rng(seed).uniform(-max_deg, max_deg))
    rot = tuple(float(v) for v in yaw_to_quat_xyzw(ep.start_yaw + offset))
    return ep.model_copy(update={"start_rotation": rot})


def check_methods(cfg: EvalConfig) -> dict[str, str]:
    """Checkpoint digests; a missing one fails before anything runs, naming the file and the command."""
    from toolkit.rl.planner import read_checkpoint

    digests = {}
    for m in cfg.methods:
        if m.planner in ("expert", "labels"):  # both read the scenes' trackability maps
            digests[m.name] = _trackability_digest(cfg)
        if m.planner != "policy":
            continue
        if not m.checkpoint:
            raise DataError(f"method '{m.name}' (planner policy) needs checkpoint: <policy.pt>")
        if not Path(m.checkpoint).is_file():
            how = f"safenav train {m.train_config}" if m.train_config else "safenav train policies/<name>.yaml"
            raise DataError(f"method '{m.name}': checkpoint {m.checkpoint} does not exist; train it with `{how}`")
        ck = read_checkpoint(m.checkpoint)
        missing = [mode.value for mode in m.modes or () if mode.value not in ck["networks"]]
        if missing:
            raise DataError(f"method '{m.name}': modes {missing} have no network in {m.checkpoint}")
        digests[m.name] = sha256_file(Path(m.checkpoint))[:16]
    return digests


def split_scenes(cfg: EvalConfig) -> tuple[dict[str, list[PointNavEpisode]], dict[str, str]]:
    """The evaluated episodes by scene (``scenes``, ``episodes_per_scene``) and those scenes' spec paths."""
    episodes, scenes = load_split(cfg.dataset, cfg.split)
    by_scene = group_by_scene(episodes)
    if cfg.scenes is not None:
        check_scenes(cfg.scenes, by_scene, cfg.split, cfg.dataset)
        by_scene = {s: eps for s, eps in by_scene.items() if s in set(cfg.scenes)}
        scenes = {s: p for s, p in scenes.items() if s in by_scene}
    if cfg.episodes_per_scene:
        by_scene = {s: eps[: cfg.episodes_per_scene] for s, eps in by_scene.items()}
    return by_scene, scenes


def _trackability_digest(cfg: EvalConfig) -> str:
    """One digest of the split's trackability maps (the Safe expert reads them): a rebuilt map reruns its
    parts. A missing map fails first, naming the command that builds it."""
    import hashlib

    from toolkit.scenes.trackability import FILE_NAME

    _, scenes = split_scenes(cfg)
    h = hashlib.sha256()
    for scene_id in sorted(scenes):
        path = Path(scenes[scene_id]).parent / FILE_NAME
        if not path.is_file():
            raise DataError(
                f"the Safe expert needs {path}: build the trackability maps with `safenav generate <dataset config>`"
            )
        h.update(sha256_file(path).encode())
    return h.hexdigest()[:16]


# evaluation settings that do not change a part's rows (how it runs, what is reported, how many trials)
_NOT_IN_PART_KEY = (
    "name",
    "results_dir",
    "methods",
    "compare",
    "trials",
    "workers",
    "executor",
    "ray_address",
    "figure_episodes",
    "rerun_episodes",
)


# method options added after parts were committed, left out of the key while they hold the default that
# keeps the behaviour from before they existed (committed parts stay valid; setting one reruns the part)
_LATER_METHOD_DEFAULTS = {
    ("shield", "escape"): False,
    ("shield", "view_points"): 0,
    ("shield", "view_steps"): 2,
    ("shield", "view_fallback"): "policy",
    ("shield", "undo_blank"): 0,
    ("shield", "undo_hold"): 4,
    ("shield", "trapped"): "most_space",
    ("shield", "undo_forward"): False,
    ("shield", "undo_repeats"): 0,
    ("shield", "undo_handover"): False,
    ("shield", "held_back"): False,
    ("shield", "stuck_revisits"): 0,
    ("shield", "stuck_hold"): False,
    ("shield", "patience"): 0,
    ("shield", "bold_steps"): 30,
    ("shield", "bold"): "normal",
    ("switch",): None,
    ("view",): None,
    ("stack",): None,
}


# the same for evaluation settings (the stack's SLAM options, ...)
_LATER_CONFIG_DEFAULTS = {
    ("stack", "slam", "navmap", "worker"): "inline",
    ("stack", "slam", "ba", "worker"): "inline",
    ("stack", "slam", "ba", "every"): 1,
    ("stack", "slam", "loop", "gate_matches"): 0,
    ("stack", "clearance_cost"): 0.0,
    ("stack", "clearance_band"): 0.3,
    ("stack", "blank_cost"): 0.0,
    ("stack", "blank_radius"): 0.3,
    ("stack", "blank_ahead"): 0.0,
}


def _without_later_defaults(config_json: dict, later: dict) -> dict:
    out = json.loads(json.dumps(config_json))
    for path, default in later.items():
        *sections, option = path
        where = out
        for section in sections:
            where = where.get(section) if isinstance(where, dict) else None
        if isinstance(where, dict) and option in where and where[option] == default:
            where.pop(option)
    return out


def part_key(cfg_json: dict, method_json: dict, checkpoint_sha256: str | None) -> str:
    """What a part's rows depend on: the evaluation settings, the method and its checkpoint's bytes. A
    finished part is reused on a rerun only under the same key (a retrained checkpoint or an edited
    config reruns it instead of reporting stale rows, and so does a change of the simulator: SIM_REVISION)."""
    settings = _without_later_defaults(cfg_json, _LATER_CONFIG_DEFAULTS)
    what = {k: v for k, v in settings.items() if k not in _NOT_IN_PART_KEY}
    what.update(
        method=_without_later_defaults(method_json, _LATER_METHOD_DEFAULTS),
        checkpoint_sha256=checkpoint_sha256,
        sim_revision=SIM_REVISION,
    )
    return hashlib.sha256(json.dumps(what, sort_keys=True).encode()).hexdigest()[:16]


def part_path(out: Path, method: str, scene: str, trial: int) -> Path:
    return confined(Path(out) / "parts", method, f"{scene}_t{trial}.json")


def _read_part(path: Path, key: str, episodes: list | None = None) -> list[dict] | None:
    """The rows of a finished part made under ``key``, else None (missing, stale or unreadable). With
    ``episodes`` (the dataset's, in order) the rows must be theirs too: the key names the dataset's folder, not
    its contents, so a dataset regenerated with other episodes makes its old parts stale."""
    try:
        part = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    if not (isinstance(part, dict) and part.get("key") == key):
        return None
    rows = part["rows"]
    if episodes is not None and _episode_marks(rows) != [_episode_mark(e) for e in episodes]:
        return None
    return rows


def _episode_mark(ep) -> tuple[str, list[float]]:
    return ep.episode_id, [round(float(v), 3) for v in ep.goal.position[:2]]


def _episode_marks(rows: list[dict]) -> list[tuple[str, list[float]]]:
    return [(r.get("episode_id"), r.get("goal")) for r in rows]


def eval_job(
    cfg_json: dict, method_json: dict, scene_path: str, episodes_json: list[dict], trial: int, out: str, key: str
):
    """Run one method over some episodes of a scene for one trial; writes and returns the rows."""
    import torch

    from toolkit.metrics.trajectory import ate
    from toolkit.planners import action_mode_of, make_planner
    from toolkit.planning.loop import run_episode
    from toolkit.scenes.spec import SceneSpec
    from toolkit.sim.env import make_env

    torch.set_num_threads(1)
    cfg = EvalConfig.model_validate(cfg_json)
    method = MethodConfig.model_validate(method_json)
    base_eps = [PointNavEpisode.model_validate(e) for e in episodes_json]
    seeds = [trial_seed(cfg.seed, e.episode_id, trial) for e in base_eps]
    episodes = [jittered(e, s, cfg.start_yaw_jitter_deg) for e, s in zip(base_eps, seeds, strict=True)]

    env_cfg = cfg.env.model_copy(update={"action_mode": action_mode_of(method)})
    env = make_env(SceneSpec.load(scene_path), episodes, config=env_cfg)
    rows = []
    for i, (ep, seed) in enumerate(zip(episodes, seeds, strict=True)):
        spec = SimpleNamespace(**dict(method), env=env_cfg, seed=seed, dataset=cfg.dataset)  # what make_planner reads
        planner = make_planner(spec, env)
        est, gt, xy, modes, features, actions = [], [], [], [], [], []

        def observe(rec, est=est, gt=gt, xy=xy, modes=modes, features=features, actions=actions):
            if rec.action is not None:  # what `safenav eval --replay` drives again
                a = rec.action
                # velocities as the shortest text that gives back the same float32 (what the env was sent)
                actions.append([float(str(np.float32(v))) for v in a] if np.ndim(a) else int(a))
            est.append(rec.stack.T_map_camera(rec.perception))
            gt.append(np.asarray(rec.info["T_world_camera"], float).reshape(4, 4))
            T = np.asarray(rec.info["T_world_base"], float).reshape(4, 4)
            xy.append([round(float(T[0, 3]), 3), round(float(T[1, 3]), 3)])
            modes.append(rec.planner_info.get("mode", ""))
            features.append(int(rec.perception.n_features))

        t0 = time.perf_counter()
        o = run_episode(env, i, planner, cfg.stack_of(method), observer=observe)
        err = ate(np.array(est), np.array(gt), "se3")["rmse"] if len(est) >= 3 else 0.0
        steps_by_mode = o.extra.get("mode_steps", {})
        rows.append(
            {
                "method": method.name,
                "scene": ep.scene_id,
                "episode_id": ep.episode_id,
                "trial": trial,
                "seed": seed,
                "outcome": o.outcome,
                "success": o.success,
                "spl": o.spl,
                "path_length": o.path_length,
                "geodesic_distance": o.geodesic_distance,
                "steps": o.steps,
                "lost_frames": o.lost_frames,
                "ate_cm": round(100 * err, 2),
                "mode_steps": steps_by_mode,
                "planner_stats": {k: v for k, v in o.extra.items() if k != "mode_steps"},
                "pose_source": o.pose_source,
                "goal": [round(float(v), 3) for v in ep.goal.position[:2]],
                "trajectory": xy,
                "modes": modes,
                "features": features,
                "actions": actions,
                "seconds": round(time.perf_counter() - t0, 2),
            }
        )
    env.close()
    path = part_path(Path(out), method.name, Path(scene_path).parent.name, trial)
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(path, json_text({"key": key, "rows": rows}, sort_keys=True) + "\n")
    return rows


def evaluate(cfg: EvalConfig) -> dict:
    """Run (or finish) the evaluation and write results.json, results.md, episodes.csv and figures."""
    digests = check_methods(cfg)
    out = confined(cfg.results_dir, cfg.name)
    with run_lock(out, "eval") as workers_lock:
        return _evaluate(cfg, digests, out, workers_lock)


def _evaluate(cfg: EvalConfig, digests: dict, out: Path, workers_lock: Path) -> dict:
    from toolkit.evaluation.report import write_report

    by_scene, scenes = split_scenes(cfg)
    cfg_json = cfg.model_dump(mode="json")
    jobs, total = [], 0
    keys = {m.name: part_key(cfg_json, m.model_dump(mode="json"), digests.get(m.name)) for m in cfg.methods}
    for m in cfg.methods:
        for scene, eps in by_scene.items():
            for trial in range(cfg.trials):
                total += len(eps)
                if _read_part(part_path(out, m.name, scene, trial), keys[m.name], eps) is not None:
                    continue
                ep_json = [e.model_dump(mode="json") for e in eps]
                jobs.append(
                    (cfg_json, m.model_dump(mode="json"), str(scenes[scene]), ep_json, trial, str(out), keys[m.name])
                )
    t0 = time.perf_counter()
    done_now = 0
    with progress() as bar:
        task = bar.add_task(f"eval {cfg.name}", total=total, completed=total - sum(len(j[3]) for j in jobs))

        def on_done(rows):
            nonlocal done_now
            done_now += len(rows)
            bar.advance(task, len(rows))

        run_jobs(eval_job, jobs, on_done, cfg.workers, cfg.executor, cfg.ray_address, workers_lock)
    rows = []
    for m in cfg.methods:
        for scene in by_scene:
            for trial in range(cfg.trials):
                path = part_path(out, m.name, scene, trial)
                part = _read_part(path, keys[m.name], by_scene[scene])
                if part is None:
                    raise DataError(f"{path} was not written; rerun the evaluation")
                rows += part
    timing = {"seconds_this_run": round(time.perf_counter() - t0, 1), "episodes_run_now": done_now}
    results = write_report(cfg, rows, digests, out, scenes, timing)
    record_views(cfg, by_scene, scenes, out)
    return results


def record_views(cfg: EvalConfig, by_scene: dict, scenes: dict, out: Path) -> list[Path]:
    """Rerun recordings (trial 0) of the first ``rerun_episodes`` episodes for the last compared method
    (Safe-Nav in the default config), viewable with ``safenav view``."""
    from toolkit.record.recorder import RecordConfig, prepared, record_job
    from toolkit.record.rerun_log import log_episode

    if cfg.rerun_episodes == 0:
        return []
    name = cfg.comparisons()[0][1] if cfg.comparisons() else cfg.methods[0].name
    m = next(x for x in cfg.methods if x.name == name)
    target = out / "recordings" / m.name
    done = []
    for scene, eps in by_scene.items():
        for ep in eps[: cfg.rerun_episodes - len(done)]:
            folder = target / "episodes" / ep.episode_id
            if not (folder / "episode.rrd").is_file():
                seed = trial_seed(cfg.seed, ep.episode_id, 0)
                rc = RecordConfig(
                    name=safe_name_from(f"{cfg.name}-{m.name}"),  # a row name may hold spaces and run long
                    dataset=cfg.dataset,
                    split=cfg.split,
                    output_dir=str(target),
                    planner=m.planner,
                    checkpoint=m.checkpoint,
                    deterministic=m.deterministic,
                    seed=seed,
                    slam=cfg.stack.pose == "slam",
                    env=cfg.env,
                    stack=cfg.stack_of(m),
                    dwa=m.dwa,
                )
                episode = jittered(ep, seed, cfg.start_yaw_jitter_deg)
                record_job(
                    prepared(rc).model_dump(mode="json"),
                    str(scenes[scene]),
                    [episode.model_dump(mode="json")],
                    str(target),
                )
                log_episode(folder, save=folder / "episode.rrd")
            done.append(folder / "episode.rrd")
        if len(done) >= cfg.rerun_episodes:
            break
    return done
