"""``safenav bench train``: training throughput with SLAM on and with ground-truth pose, the network's
forward/backward time per batch, and the projected wall time of the paper's 1500-task schedule."""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path


def add_parser(sub) -> None:
    p = sub.add_parser("train", help="training env steps/s (SLAM / ground truth), net time, 1500-task projection")
    p.add_argument("--dataset", default="data/demo", help="a generated dataset with a train split")
    p.add_argument("--tasks", type=int, default=4, help="tasks per pose source")
    p.add_argument("--steps-per-task", type=float, default=None, help="for the projection (default: measured)")
    p.add_argument(
        "--workers",
        type=int,
        nargs="+",
        default=[1, 2],
        help="rollout worker processes to compare (each with envs = workers: tasks per round on the same weights)",
    )


def _net_time(batch: int = 64) -> dict:
    import torch

    from toolkit.rl.modes import Mode
    from toolkit.rl.networks import ModeNetwork
    from toolkit.rl.observations import ObservationConfig

    h, w = ObservationConfig().size
    net = ModeNetwork(Mode.NORMAL)
    x = {
        "rgb": torch.rand(batch, 3, h, w),
        "depth": torch.rand(batch, 1, h, w),
        "fpm": torch.rand(batch, 1, h, w),
        "nonspatial": torch.rand(batch, 2),
    }
    times = []
    for _ in range(3):
        t0 = time.perf_counter()
        logits, v = net(x)
        (logits.sum() + v.sum()).backward()
        times.append(time.perf_counter() - t0)
    with torch.no_grad():
        one = {k: t[:1] for k, t in x.items()}
        net(one)
        t0 = time.perf_counter()
        for _ in range(10):
            net(one)
    return {
        "normal_net_fwd_bwd_batch64_ms": round(1000 * min(times), 1),
        "normal_net_act_ms": round(100 * (time.perf_counter() - t0), 2),
        "normal_net_params": sum(p.numel() for p in net.parameters()),
    }


def run(args: argparse.Namespace) -> dict:
    from toolkit.config import validate_model
    from toolkit.rl.train import TrainConfig, Trainer

    result: dict = {"benchmark": "train", "dataset": args.dataset}
    steps_per_task = []
    with tempfile.TemporaryDirectory() as tmp:
        for pose in ("ground_truth", "slam"):
            for workers in args.workers:
                cfg = validate_model(
                    {
                        "name": f"bench-{pose}-{workers}",
                        "dataset": args.dataset,
                        "runs_dir": tmp,
                        "phases": [{"name": "normal", "tasks": args.tasks, "act": ["normal"], "learn": ["normal"]}],
                        "ppo": {"rollout_steps": 64},
                        "env": {"max_episode_steps": 200},
                        "stack": {"pose": pose},
                        "checkpoint_every": 1000,
                        "envs": workers,
                        "workers": workers,
                    },
                    TrainConfig,
                )
                summary = Trainer(cfg).run()
                rows = [json.loads(ln) for ln in (Path(tmp) / cfg.name / "tasks.jsonl").read_text().splitlines()]
                steps_per_task += [r["steps"] for r in rows]
                rate = summary["steps_per_s_this_session"]
                result[f"steps_per_s_{pose}_workers{workers}"] = rate
                if workers == args.workers[0]:
                    result[f"steps_per_s_{pose}"] = rate
    result.update(_net_time())
    spt = args.steps_per_task or sum(steps_per_task) / max(len(steps_per_task), 1)
    result["steps_per_task"] = round(spt, 1)
    best = max(args.workers)
    for pose in ("ground_truth", "slam"):
        rate = result[f"steps_per_s_{pose}_workers{best}"]
        result[f"projected_1500_tasks_h_{pose}"] = round(1500 * spt / rate / 3600, 2)
    result["target_h"] = 3.0
    return result
