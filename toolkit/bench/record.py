"""``safenav bench record``: frames recorded per second with 2 workers (the oracle with SLAM on and off,
and the Safe expert writing expert labels with SLAM off, 640x480) and the peak memory of a worker
(target: >= 25 frames/s with SLAM on)."""

from __future__ import annotations

import argparse
import resource
import tempfile
import time


def add_parser(sub) -> None:
    p = sub.add_parser("record", help="recorded frames/s with 2 workers, SLAM on and off; peak worker memory")
    p.add_argument("--dataset", default="data/demo")
    p.add_argument("--episodes", type=int, default=4)
    p.add_argument("--workers", type=int, default=2)


def run(args: argparse.Namespace) -> dict:
    from toolkit.config import validate_model
    from toolkit.record.recorder import RecordConfig, record

    result: dict = {"benchmark": "record", "workers": args.workers, "resolution": "640x480"}
    runs = {
        "slam_on": ("oracle", "none", True),
        "slam_off": ("oracle", "none", False),
        "expert_labels": ("expert", "expert", False),
    }
    for key, (planner, labels, slam) in runs.items():
        with tempfile.TemporaryDirectory() as tmp:
            cfg = validate_model(
                {
                    "name": "bench",
                    "dataset": args.dataset,
                    "split": "train",
                    "max_episodes": args.episodes,
                    "output_dir": tmp,
                    "planner": planner,
                    "labels": labels,
                    "slam": slam,
                    "workers": args.workers,
                    "episodes_per_job": 1,
                    "env": {"max_episode_steps": 60},
                },
                RecordConfig,
            )
            t0 = time.perf_counter()
            summary = record(cfg)
            result[f"frames_per_s_{key}"] = round(summary["frames_now"] / (time.perf_counter() - t0), 2)
            result[f"frames_{key}"] = summary["frames_now"]
    result["peak_worker_rss_mb"] = round(resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024, 1)
    result["target_frames_per_s_slam_on"] = 25
    return result
