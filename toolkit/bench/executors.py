"""``safenav bench executors``: the same small evaluation on local worker processes and as Ray tasks on a
Ray head started on the loopback address with as many CPUs (``ray start --head``, as a cluster is
started): jobs (one per method, apartment and trial) and episodes per second, and whether the two gave
the same results."""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path


def add_parser(sub) -> None:
    p = sub.add_parser("executors", help="jobs/s of one evaluation on local workers and on a local Ray")
    p.add_argument("--dataset", default="data/demo")
    p.add_argument("--split", default="test")
    p.add_argument("--trials", type=int, default=4, help="trials per episode (one job per method, scene, trial)")
    p.add_argument("--workers", type=int, default=2, help="local worker processes = Ray CPUs")
    p.add_argument("--steps", type=int, default=60, help="max steps per episode")


def _config(args: argparse.Namespace, results_dir: str, executor: str, address: str | None) -> dict:
    return {
        "name": "bench-executors",
        "dataset": args.dataset,
        "split": args.split,
        "trials": args.trials,
        "methods": [{"name": "Oracle", "planner": "oracle"}, {"name": "DWA", "planner": "dwa"}],
        "env": {"max_episode_steps": args.steps},
        "stack": {"pose": "ground_truth"},
        "results_dir": results_dir,
        "workers": args.workers,
        "executor": executor,
        "ray_address": address,
        "figure_episodes": 0,
        "rerun_episodes": 0,
    }


def _comparable(results: dict) -> str:
    """results.json without its config (the folders and the executor differ by design)."""
    out = {k: v for k, v in results.items() if k != "config"}
    return json.dumps(out, sort_keys=True, default=str)


def _evaluate(args: argparse.Namespace, folder: Path, executor: str, address: str | None = None):
    from toolkit.config import validate_model
    from toolkit.evaluation.config import EvalConfig
    from toolkit.evaluation.run import evaluate

    cfg = validate_model(_config(args, str(folder), executor, address), EvalConfig)
    t0 = time.perf_counter()
    res = evaluate(cfg)
    return cfg, res, time.perf_counter() - t0


def run(args: argparse.Namespace) -> dict:
    import ray

    from toolkit.ray_cluster import loopback_head

    result: dict = {"benchmark": "executors", "workers": args.workers, "dataset": args.dataset}
    seen = []
    with tempfile.TemporaryDirectory() as tmp:
        for executor in ("local", "ray"):
            if executor == "ray":
                with loopback_head(args.workers) as address:
                    try:
                        cfg, res, seconds = _evaluate(args, Path(tmp) / executor, executor, address)
                    finally:
                        ray.shutdown()
            else:
                cfg, res, seconds = _evaluate(args, Path(tmp) / executor, executor)
            jobs = len(list((Path(tmp) / executor / cfg.name / "parts").glob("*/*.json")))
            episodes = res["episodes"] * cfg.trials * len(cfg.methods)
            result[executor] = {
                "jobs": jobs,
                "episodes": episodes,
                "seconds": round(seconds, 1),
                "jobs_per_s": round(jobs / seconds, 3),
                "episodes_per_s": round(episodes / seconds, 3),
            }
            seen.append(_comparable(res))
    result["same_results"] = seen[0] == seen[1]
    result["ray_over_local"] = round(result["ray"]["episodes_per_s"] / result["local"]["episodes_per_s"], 3)
    return result
