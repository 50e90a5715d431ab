"""``safenav bench NAME``: benchmarks that print one JSON line each."""

from __future__ import annotations

import argparse
from collections.abc import Callable

from toolkit.bench import executors, flat, plan, ppo, record, reliability, render, slam, texture, trackability, train

BENCHMARKS: dict[str, Callable[[argparse.Namespace], dict]] = {
    "render": render.run,
    "slam": slam.run,
    "plan": plan.run,
    "ppo-cartpole": ppo.run,
    "train": train.run,
    "record": record.run,
    "trackability": trackability.run,
    "reliability": reliability.run,
    "executors": executors.run,
    "flat": flat.run,
    "flat-policy": flat.run_policy,
    "texture": texture.run,
}


def add_bench_parsers(sub) -> None:
    render.add_parser(sub)
    slam.add_parser(sub)
    plan.add_parser(sub)
    ppo.add_parser(sub)
    train.add_parser(sub)
    record.add_parser(sub)
    trackability.add_parser(sub)
    reliability.add_parser(sub)
    executors.add_parser(sub)
    flat.add_parser(sub)
    flat.add_policy_parser(sub)
    texture.add_parser(sub)
